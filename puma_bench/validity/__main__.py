from puma_bench.checks.validity import main

if __name__ == "__main__":
    raise SystemExit(main())
