/* Reads commands on stdin, runs them in the precision named by argv[1] (double | float). */
#include <stdio.h>
#include <string.h>

int consumer_run(FILE *in);
int consumer_run_f(FILE *in);

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: consumer double|float < commands\n");
        return 2;
    }
    if (strcmp(argv[1], "double") == 0) return consumer_run(stdin);
    if (strcmp(argv[1], "float") == 0) return consumer_run_f(stdin);
    fprintf(stderr, "consumer: precision %s is neither double nor float\n", argv[1]);
    return 2;
}
