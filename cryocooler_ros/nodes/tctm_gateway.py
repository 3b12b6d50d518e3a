"""The ``tctm_gateway``  node (placeholder until its issue lands)."""

import sys


def main(args: list[str] | None = None) -> int:
    """Log that the node is not implemented yet and exit non-zero."""
    print("tctm_gateway: not implemented yet", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
