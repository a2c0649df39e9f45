"""CLI commands: parse options, call the layers below, print. No algorithm lives here."""
