"""``python -m semfuse_cli`` runs the command-line tool."""

import sys

if __name__ == "__main__":
    try:  # Ctrl-C while Python still loads the tool: the same exit as later
        from semfuse_cli.cli import main
    except KeyboardInterrupt:
        print("semfuse: interrupted", file=sys.stderr)
        sys.exit(130)
    main()
