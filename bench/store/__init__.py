"""The store: what a result is (source hashes, :mod:`bench.store.identity`), the tidy results
table (:mod:`bench.store.results`), the code version written into rows, and where the shipped
files are."""
