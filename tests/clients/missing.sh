#!/bin/sh
# Stands in for a client program that is not installed: the test fails and says why.
echo "$1 not found: run scripts/setup.sh test, which installs it" >&2
exit 1
