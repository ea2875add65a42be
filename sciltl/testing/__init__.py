"""Reference evaluators the tests compare the fast paths against, and helpers they share
with the benchmarks."""
