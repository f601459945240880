"""Benchmarks of acld (``make bench``); figures go to stdout and a JSON file."""
