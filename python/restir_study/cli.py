"""Command line entry point `restir-study` (placeholder, to be replaced)."""

import sys


def main(argv=None) -> int:
    print("restir-study: not implemented yet")
    sys.exit(1)


if __name__ == "__main__":
    main()
