#!/bin/bash
# compare two digest outputs without their CPU times
diff <(sed 's/ [0-9.]*s / /' "$1" | grep -v "^total\|^[0-9a-f]\{32\}$") <(sed 's/ [0-9.]*s / /' "$2" | grep -v "^total\|^[0-9a-f]\{32\}$") && echo SAME
