"""One module per `videodrive` subcommand, each with `register(subparsers)`."""
