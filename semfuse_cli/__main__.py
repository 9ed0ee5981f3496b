"""``python -m semfuse_cli`` runs the command-line tool."""

from semfuse_cli.cli import main

if __name__ == "__main__":
    main()
