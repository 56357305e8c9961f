"""``python -m puma_bench [experiment=NAME] [key=value ...]``: the experiment app (:mod:`puma_bench.app.cli`)."""

from puma_bench.app.cli import main

if __name__ == "__main__":
    main()
