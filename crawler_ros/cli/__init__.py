"""The ``crawler-ros`` command line."""
