"""The fuzz properties of tests/test_fuzz.py with many random examples, run by hand:

    python tests/fuzz_long.py --examples 2000 [--seed 7] [-k model]

Each property gets N examples drawn at random from the seed (default: a new seed each
time, printed, so that a failure can be rerun with --seed). CI runs the same properties
with a few derandomized examples (``pytest tests/test_fuzz.py``). A failing example is
printed by hypothesis, shrunk to a small one. Exit code: pytest's.
"""
import argparse
import os
import random
import sys
from pathlib import Path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--examples", type=int, default=1000,
                    help="examples per property (default 1000)")
    ap.add_argument("--seed", type=int, default=None, help="random seed (default: new)")
    ap.add_argument("-k", default=None, help="only the properties matching (pytest -k)")
    args = ap.parse_args(argv)
    if args.examples < 1:
        ap.error("--examples must be >= 1")
    seed = random.randrange(2 ** 31) if args.seed is None else args.seed
    print(f"fuzz: {args.examples} examples per property, seed {seed}", flush=True)
    os.environ["RATTLE_FUZZ_EXAMPLES"] = str(args.examples)
    os.environ["RATTLE_FUZZ_SEED"] = str(seed)
    import pytest

    here = Path(__file__).resolve().parent
    extra = ["-k", args.k] if args.k else []
    return pytest.main(["-q", "-p", "no:cacheprovider", str(here / "test_fuzz.py"), *extra])


if __name__ == "__main__":
    sys.exit(main())
