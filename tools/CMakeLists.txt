# tools/ holds the plotting scripts (run with Debian's /usr/bin/python3); nothing to build.
