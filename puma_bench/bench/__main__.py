from puma_bench.checks.bench import main

if __name__ == "__main__":
    main()
