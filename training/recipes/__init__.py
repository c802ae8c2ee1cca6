"""What `make policy` and `make experiments` run: the recipes (book) and their stages (policy, matrix)."""
