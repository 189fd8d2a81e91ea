/*
 * ironcal's compiled CSV text routines: plain decimal fields to doubles, doubles to %.Ng / %.Nf text.
 *
 * Loaded by ironcal/csv_native.py with ctypes (no Python headers: a plain shared library), built when the
 * package is installed (hatch_build.py). Each routine gives exactly what the Python path gives, or says
 * it did not take the block (-1) and leaves it to that path:
 *
 * - ironcal_parse_block: the doubles strtod (and so Python's float, numpy's loadtxt) returns for fields
 *   [+-]digits[.digits][(e|E)[+-]digits] (a digit on at least one side of the point), one delimiter
 *   between fields, a newline after each row's last. A mantissa below 2^53 with a power of ten of at most
 *   22 is one correctly rounded IEEE multiplication or division (Clinger's fast path); any other field is
 *   strtod's, on a copy ended by a NUL. Anything else (a space, nan, a value beyond a double) is -1.
 * - ironcal_format_block: the characters of Python's "%.Ng" (1 <= N <= 15) or "%.Nf" (N <= 15) of each
 *   value. The value is scaled to an integer of N digits by one multiplication or division by an exact
 *   power of ten; where that rounding cannot decide (within 4 units in the last place of a tie), and for
 *   magnitudes beyond it, snprintf writes the value (glibc's printf is correctly rounded, ties to even,
 *   as Python's formatting is); nan and infinities are written as Python writes them.
 *
 * Both refuse (-1) when the compiler evaluates doubles in a wider type (FLT_EVAL_METHOD != 0), where a
 * single IEEE rounding is not what the arithmetic gives.
 */
#include <float.h>
#include <locale.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Bumped whenever a signature or a contract changes: the loader refuses a library of another version. */
#define IRONCAL_CSV_NATIVE_VERSION 1

/* Longest field handed to strtod, in characters; a longer one refuses the block. */
#define LONGEST_FIELD 64

#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD == 0
#define EXACT_DOUBLES 1
#else
#define EXACT_DOUBLES 0
#endif

static const double POW10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

int ironcal_csv_native_version(void) { return EXACT_DOUBLES ? IRONCAL_CSV_NATIVE_VERSION : 0; }

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* One field from p (ending before `end`, at a delimiter or newline): its double in *out; the character after
 * the field returned, or NULL when the field is not a plain decimal or its value is not finite. */
static const char *parse_field(const char *p, const char *end, double *out) {
    const char *start = p;
    int negative = 0;
    if (p < end && (*p == '+' || *p == '-')) {
        negative = *p == '-';
        p++;
    }
    uint64_t mantissa = 0;
    int digits = 0, exact = 1;
    long places = 0;
    for (; p < end && is_digit(*p); p++, digits++) {
        if (mantissa <= (UINT64_MAX - 9) / 10)
            mantissa = mantissa * 10 + (uint64_t)(*p - '0');
        else
            exact = 0;
    }
    if (p < end && *p == '.') {
        for (p++; p < end && is_digit(*p); p++, digits++, places++) {
            if (mantissa <= (UINT64_MAX - 9) / 10)
                mantissa = mantissa * 10 + (uint64_t)(*p - '0');
            else
                exact = 0;
        }
    }
    if (!digits)
        return NULL;
    long exponent = 0;
    if (p < end && (*p == 'e' || *p == 'E')) {
        p++;
        int exponent_negative = 0;
        if (p < end && (*p == '+' || *p == '-')) {
            exponent_negative = *p == '-';
            p++;
        }
        if (p >= end || !is_digit(*p))
            return NULL;
        for (; p < end && is_digit(*p); p++)
            if (exponent < 100000)
                exponent = exponent * 10 + (*p - '0');
        if (exponent_negative)
            exponent = -exponent;
    }
    long power = exponent - places;
    if (exact && mantissa < (1ULL << 53) && power >= -22 && power <= 22) {
        double v = (double)mantissa;
        v = power >= 0 ? v * POW10[power] : v / POW10[-power];
        *out = negative ? -v : v;
        return p;
    }
    size_t length = (size_t)(p - start);
    if (length >= LONGEST_FIELD)
        return NULL;
    const struct lconv *lc = localeconv();
    if (!lc || strcmp(lc->decimal_point, ".") != 0)
        return NULL; /* strtod would read another point */
    char copy[LONGEST_FIELD];
    memcpy(copy, start, length);
    copy[length] = '\0';
    char *stop = NULL;
    double v = strtod(copy, &stop);
    if (stop != copy + length || !isfinite(v))
        return NULL;
    *out = v;
    return p;
}

/*
 * Parse `length` bytes of rows of `columns` fields separated by `delimiter`, each row ending in '\n', into
 * out (room for `capacity` doubles, row after row). Returns the number of values, or -1 when the block is
 * not plain (see the top of the file) or holds more than `capacity` values.
 */
long ironcal_parse_block(const char *text, size_t length, int columns, char delimiter, double *out, size_t capacity) {
    if (!EXACT_DOUBLES || columns < 1 || !length || text[length - 1] != '\n')
        return -1;
    if (delimiter == '\n' || delimiter == '.' || delimiter == '+' || delimiter == '-' || delimiter == 'e' ||
        delimiter == 'E' || is_digit(delimiter))
        return -1;
    const char *p = text, *end = text + length;
    size_t n = 0;
    while (p < end) {
        for (int column = 0; column < columns; column++) {
            if (n >= capacity)
                return -1;
            p = parse_field(p, end, &out[n++]);
            if (!p || p >= end)
                return -1;
            char want = column == columns - 1 ? '\n' : delimiter;
            if (*p != want)
                return -1;
            p++;
        }
    }
    return (long)n;
}

static const char DIGIT_PAIRS[201] = "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
                                     "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
                                     "8081828384858687888990919293949596979899";

/* The decimal digits of v (below 100 000), exactly `count` of them (zeros on the left), written at out. */
static void put_digits(char *out, unsigned v, int count) {
    char *p = out + count;
    for (; count >= 2; count -= 2) {
        p -= 2;
        memcpy(p, &DIGIT_PAIRS[2 * (v % 100)], 2);
        v /= 100;
    }
    if (count)
        p[-1] = (char)('0' + v % 10);
}

/* The four digits of v (below 10 000) at out. */
static void put4(char *out, uint32_t v) {
    memcpy(out, &DIGIT_PAIRS[2 * (v / 100)], 2);
    memcpy(out + 2, &DIGIT_PAIRS[2 * (v % 100)], 2);
}

/* The sixteen digits of v (below 10^16, zeros on the left) at out, in independent 32-bit steps, then sixteen
 * '0' after them (room for the fixed-size moves of the callers). */
static void put16(char *out, uint64_t v) {
    uint32_t high = (uint32_t)(v / 100000000), low = (uint32_t)(v % 100000000);
    put4(out, high / 10000);
    put4(out + 4, high % 10000);
    put4(out + 8, low / 10000);
    put4(out + 12, low % 10000);
    memset(out + 16, '0', 16);
}

static const uint64_t POW10_INT[17] = {1ULL,
                                        10ULL,
                                        100ULL,
                                        1000ULL,
                                        10000ULL,
                                        100000ULL,
                                        1000000ULL,
                                        10000000ULL,
                                        100000000ULL,
                                        1000000000ULL,
                                        10000000000ULL,
                                        100000000000ULL,
                                        1000000000000ULL,
                                        10000000000000ULL,
                                        100000000000000ULL,
                                        1000000000000000ULL,
                                        10000000000000000ULL};

/* s (0 <= s < 2^53, an integer-scaled value) rounded to the nearest integer in *r, when the double decides
 * it: more than 4 units in the last place of s from a tie (s is the exact value after one rounding). */
static int rounded(double s, double *r) {
    double below = (double)(uint64_t)s; /* floor, for s >= 0 */
    uint64_t bits;
    memcpy(&bits, &s, sizeof bits);
    bits += 1;
    double next;
    memcpy(&next, &bits, sizeof next); /* the next double up: s is finite and below 2^53 */
    double from_tie = fabs(s - below - 0.5);
    if (!(from_tie > 4 * (next - s)))
        return 0;
    *r = below + (s - below > 0.5);
    return 1;
}

/* ax * 10^power in *s (one rounding), when the power is exact (|power| <= 22). */
static int scaled(double ax, int power, double *s) {
    if (power > 22 || power < -22)
        return 0;
    *s = power >= 0 ? ax * POW10[power] : ax / POW10[-power];
    return 1;
}

/* "%.{precision}g" of x, not nan or infinite, at out; the characters written, or 0 when the double does not
 * decide them (the caller then asks snprintf). */
static int general(char *out, double x, int precision) {
    char *p = out;
    if (signbit(x))
        *p++ = '-';
    double ax = fabs(x);
    if (ax == 0) {
        *p++ = '0';
        return (int)(p - out);
    }
    uint64_t bits;
    memcpy(&bits, &ax, sizeof bits);
    int e2 = (int)(bits >> 52) - 1022; /* frexp's exponent for a normal double (a subnormal's is below: */
    if (!(bits >> 52))                 /* left to snprintf by the power's range) */
        return 0;
    long k = (long)(e2 - 1) * 78913; /* floor((e2 - 1) log10 2) = floor(log10 ax), or one less */
    int e0 = (int)(k >= 0 ? k >> 18 : -((-k + (1L << 18) - 1) >> 18));
    double top = POW10[precision - 1], s;
    if (!scaled(ax, precision - 1 - e0, &s))
        return 0;
    if (s < top) { /* log10 one off near a power of ten */
        e0 -= 1;
        if (!scaled(ax, precision - 1 - e0, &s))
            return 0;
    }
    if (s >= 10 * top) {
        e0 += 1;
        if (!scaled(ax, precision - 1 - e0, &s))
            return 0;
    }
    double r;
    if (!rounded(s, &r))
        return 0;
    if (r >= 10 * top) { /* 9.99..95 up to the next power of ten */
        r = top;
        e0 += 1;
    }
    uint64_t z = (uint64_t)r; /* exactly `precision` digits */
    int significant = precision;
    while (significant > 1 && z % 10 == 0) { /* %g drops the zeros after the last non-zero digit */
        z /= 10;
        significant--;
    }
    char buffer[32]; /* the digits, then copied by fixed-size moves: out has room beyond the value */
    put16(buffer, z);
    const char *d = buffer + 16 - significant;
    if (e0 >= -4 && e0 < precision) {
        if (e0 >= 0) {
            int whole = e0 + 1;
            if (significant <= whole) {
                memcpy(p, d, 16);
                memset(p + significant, '0', 16);
                p += whole;
            } else {
                memcpy(p, d, 16);
                p += whole;
                *p++ = '.';
                memcpy(p, d + whole, 16);
                p += significant - whole;
            }
        } else {
            memcpy(p, "0.00000", 8); /* "0." and the zeros after the point, -e0 - 1 of them */
            p += 2 - e0 - 1;
            memcpy(p, d, 16);
            p += significant;
        }
    } else {
        *p++ = d[0];
        if (significant > 1) {
            *p++ = '.';
            memcpy(p, d + 1, 16);
            p += significant - 1;
        }
        *p++ = 'e';
        *p++ = e0 < 0 ? '-' : '+';
        int e = abs(e0);
        int n = e >= 100 ? 3 : 2;
        put_digits(p, (unsigned)e, n);
        p += n;
    }
    return (int)(p - out);
}

/* "%.{decimals}f" of x, not nan or infinite, at out; the characters written, or 0 as for general. */
static int fixed(char *out, double x, int decimals) {
    char *p = out;
    if (signbit(x))
        *p++ = '-';
    double s = fabs(x) * POW10[decimals], r;
    if (!(s < 4503599627370496.0) || !rounded(s, &r)) /* 2^52 */
        return 0;
    uint64_t z = (uint64_t)r;
    int n = 1; /* digits of z, at least one before the point */
    while (n < 16 && z >= POW10_INT[n])
        n++;
    if (n < decimals + 1)
        n = decimals + 1;
    char buffer[32];
    put16(buffer, z);
    const char *d = buffer + 16 - n;
    int whole = n - decimals;
    memcpy(p, d, 16);
    p += whole;
    if (decimals) {
        *p++ = '.';
        memcpy(p, d + whole, 16);
        p += decimals;
    }
    return (int)(p - out);
}

/* Python's text of a nan or an infinity at out; the characters written. */
static int not_finite(char *out, double x) {
    const char *text = isnan(x) ? "nan" : x > 0 ? "inf" : "-inf";
    size_t n = strlen(text);
    memcpy(out, text, n);
    return (int)n;
}

/*
 * Format rows x columns doubles (row after row) as "%.{precision}{kind}" (kind 'g' or 'f'), joined by
 * `delimiter`, each row ended by '\n', into out (`capacity` bytes). Returns the bytes written, or -1 when
 * the format is not one of those (see the top of the file) or the text does not fit.
 */
long ironcal_format_block(const double *x, size_t rows, size_t columns, int precision, char kind, char delimiter,
                          char *out, size_t capacity) {
    if (!EXACT_DOUBLES || columns < 1)
        return -1;
    if (kind == 'g' ? precision < 1 || precision > 15 : kind != 'f' || precision < 0 || precision > 15)
        return -1;
    char format[8];
    snprintf(format, sizeof format, "%%.%d%c", precision, kind);
    const size_t longest = 400; /* snprintf's "%.15f" of the largest double is 325 characters */
    size_t n = 0, column = 0;
    for (size_t i = 0; i < rows * columns; i++) {
        if (capacity - n < longest + 1)
            return -1;
        char *p = out + n;
        double v = x[i];
        int written;
        if (!isfinite(v))
            written = not_finite(p, v);
        else {
            written = kind == 'g' ? general(p, v, precision) : fixed(p, v, precision);
            if (!written)
                written = snprintf(p, longest, format, v);
            if (written <= 0 || (size_t)written >= longest)
                return -1;
        }
        n += (size_t)written;
        if (++column == columns) {
            out[n++] = '\n';
            column = 0;
        } else
            out[n++] = delimiter;
    }
    return (long)n;
}
