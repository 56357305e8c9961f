from puma_bench.app.study import main

if __name__ == "__main__":
    raise SystemExit(main())
