"""The results folder: the one type that knows its files (`folder`), files written whole or
not at all (`files`), and a run's results written into it (`write`)."""
