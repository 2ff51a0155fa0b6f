"""Benchmarks and evaluation: each prints its figures and saves them as JSON plus a Markdown table."""
