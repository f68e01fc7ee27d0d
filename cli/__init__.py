"""The `roadreg` command line (click): parse, call one library function, print."""
