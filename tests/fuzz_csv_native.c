/*
 * libFuzzer harness of src/ironcal/csv_native.c, differential: built with AddressSanitizer and
 * UndefinedBehaviorSanitizer by tests/test_csv_native.py, which runs it for a few seconds.
 *
 * - parse: the input as a block of rows (a newline added when missing), with 1-3 columns and ',' or '\t'
 *   (the first byte chooses); when the library takes the block, every field must be what strtod reads.
 * - format: the input's bytes as doubles, each written as %.9g, %.6f, %.3g, %.15g, %.0f and %.12f; the text
 *   must be glibc's snprintf's (correctly rounded, as Python's formatting is), "nan", "inf" or "-inf".
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

long ironcal_parse_block(const char *text, size_t length, int columns, char delimiter, double *out, size_t capacity);
long ironcal_format_block(const double *x, size_t rows, size_t columns, int precision, char kind, char delimiter,
                          char *out, size_t capacity);

static void check_parse(const uint8_t *data, size_t size) {
    if (size < 1)
        return;
    int columns = 1 + data[0] % 3;
    char delimiter = data[0] & 4 ? '\t' : ',';
    size_t length = size - 1;
    char *text = malloc(length + 2);
    memcpy(text, data + 1, length);
    if (!length || text[length - 1] != '\n')
        text[length++] = '\n';
    size_t capacity = length; /* at least two characters a value */
    double *values = malloc(capacity * sizeof *values);
    long n = ironcal_parse_block(text, length, columns, delimiter, values, capacity);
    if (n >= 0) {
        if (n % columns)
            abort();
        /* every field again, by strtod */
        size_t start = 0;
        long k = 0;
        char *field = malloc(length + 1); /* a field may be the whole block */
        for (size_t i = 0; i < length; i++) {
            if (text[i] != delimiter && text[i] != '\n')
                continue;
            size_t len = i - start;
            if (k >= n)
                abort();
            memcpy(field, text + start, len);
            field[len] = '\0';
            char *stop;
            double want = strtod(field, &stop);
            if (stop != field + len || !isfinite(want) || memcmp(&want, &values[k], sizeof want) != 0)
                abort();
            k++;
            start = i + 1;
        }
        if (k != n)
            abort();
        free(field);
    }
    free(values);
    free(text);
}

static void check_format(const uint8_t *data, size_t size) {
    static const struct {
        int precision;
        char kind;
    } formats[] = {{9, 'g'}, {6, 'f'}, {3, 'g'}, {15, 'g'}, {0, 'f'}, {12, 'f'}};
    for (size_t at = 0; at + 8 <= size; at += 8) {
        double x;
        memcpy(&x, data + at, sizeof x);
        for (size_t f = 0; f < sizeof formats / sizeof formats[0]; f++) {
            char got[1024], want[1024], format[8];
            long n = ironcal_format_block(&x, 1, 1, formats[f].precision, formats[f].kind, ',', got, sizeof got);
            if (n < 0)
                abort(); /* one value always fits 1024 bytes */
            got[n] = '\0';
            if (isnan(x))
                strcpy(want, "nan\n");
            else if (isinf(x))
                strcpy(want, x > 0 ? "inf\n" : "-inf\n");
            else {
                snprintf(format, sizeof format, "%%.%d%c\n", formats[f].precision, formats[f].kind);
                snprintf(want, sizeof want, format, x);
            }
            if (strcmp(got, want) != 0) {
                fprintf(stderr, "%a: got %s want %s", x, got, want);
                abort();
            }
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    check_parse(data, size);
    check_format(data, size);
    return 0;
}
