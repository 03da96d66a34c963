"""File formats in and out: the only package that parses or writes files."""
