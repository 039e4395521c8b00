"""Command-line interface ``shell-adhesion``: one module per subcommand."""
