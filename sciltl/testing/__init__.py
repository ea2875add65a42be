"""Reference evaluators the tests compare the fast paths against."""
