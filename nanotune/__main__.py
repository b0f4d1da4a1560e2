"""Allow ``python -m nanotune``."""

from nanotune.cli import main

if __name__ == "__main__":
    main()
