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
 *   as Python's formatting is); nan and infinities are written as Python writes them. In a locale whose
 *   decimal point is not '.', where snprintf would differ from Python, it refuses every block.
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
    int negative = *p == '-'; /* p < end: the block ends with a newline */
    p += negative | (*p == '+'); /* no branch: signs are random in a column */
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
        for (; p < end && is_digit(*p); p++) {
            if (exponent < 100000)
                exponent = exponent * 10 + (*p - '0');
            else
                exact = 0; /* capped: the power below would be wrong (strtod's, or refused as too long) */
        }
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

/* The n digits (1 <= n <= 4) of v (below 10^n, zeros on the left) at out. */
static void put_up_to_4(char *out, uint32_t v, int n) {
    switch (n) {
    case 1:
        out[0] = (char)('0' + v);
        break;
    case 2:
        memcpy(out, &DIGIT_PAIRS[2 * v], 2);
        break;
    case 3:
        out[0] = (char)('0' + v / 100);
        memcpy(out + 1, &DIGIT_PAIRS[2 * (v % 100)], 2);
        break;
    default:
        memcpy(out, &DIGIT_PAIRS[2 * (v / 100)], 2);
        memcpy(out + 2, &DIGIT_PAIRS[2 * (v % 100)], 2);
    }
}

/* The n digits (1 <= n <= 8) of v (below 10^n) at out. */
static void put_up_to_8(char *out, uint32_t v, int n) {
    if (n > 4) {
        put_up_to_4(out, v / 10000, n - 4);
        put_up_to_4(out + n - 4, v % 10000, 4);
    } else
        put_up_to_4(out, v, n);
}

/* The n digits (1 <= n <= 16) of v (below 10^n, zeros on the left) at out: stored straight into place, in
 * independent 32-bit steps. */
static void put_digits(char *out, uint64_t v, int n) {
    if (n > 8) {
        put_up_to_8(out, (uint32_t)(v / 100000000), n - 8);
        put_up_to_8(out + n - 8, (uint32_t)(v % 100000000), 8);
    } else
        put_up_to_8(out, (uint32_t)v, n);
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

/* z / 10^k (k <= 16) in *high and the remainder in *low: a division by a constant in each case (the compiler
 * makes it a multiplication), k being the same for most values of a column. */
static void split(uint64_t z, int k, uint64_t *high, uint64_t *low) {
    uint64_t q;
    switch (k) {
#define CASE(K, P)                                                                                                     \
    case K:                                                                                                            \
        q = z / P;                                                                                                     \
        break;
        CASE(0, 1ULL)
        CASE(1, 10ULL)
        CASE(2, 100ULL)
        CASE(3, 1000ULL)
        CASE(4, 10000ULL)
        CASE(5, 100000ULL)
        CASE(6, 1000000ULL)
        CASE(7, 10000000ULL)
        CASE(8, 100000000ULL)
        CASE(9, 1000000000ULL)
        CASE(10, 10000000000ULL)
        CASE(11, 100000000000ULL)
        CASE(12, 1000000000000ULL)
        CASE(13, 10000000000000ULL)
        CASE(14, 100000000000000ULL)
        CASE(15, 1000000000000000ULL)
    default:
        q = z / 10000000000000000ULL;
#undef CASE
    }
    *high = q;
    *low = z - q * POW10_INT[k];
}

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
    *p = '-'; /* kept by a negative value (no branch: signs are random in a column) */
    p += signbit(x) != 0;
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
    uint64_t high, low;
    if (e0 >= -4 && e0 < precision) {
        if (e0 >= 0) {
            int whole = e0 + 1;
            if (significant <= whole) {
                put_digits(p, z, significant);
                memset(p + significant, '0', (size_t)(whole - significant));
                p += whole;
            } else {
                split(z, significant - whole, &high, &low);
                put_digits(p, high, whole);
                p += whole;
                *p++ = '.';
                put_digits(p, low, significant - whole);
                p += significant - whole;
            }
        } else {
            memcpy(p, "0.0000", 6); /* "0." and the -e0 - 1 zeros after the point */
            p += 2 - e0 - 1;
            put_digits(p, z, significant);
            p += significant;
        }
    } else {
        split(z, significant - 1, &high, &low);
        *p++ = (char)('0' + high);
        if (significant > 1) {
            *p++ = '.';
            put_digits(p, low, significant - 1);
            p += significant - 1;
        }
        *p++ = 'e';
        *p++ = e0 < 0 ? '-' : '+';
        int e = abs(e0);
        int n = e >= 100 ? 3 : 2;
        put_digits(p, (uint64_t)e, n);
        p += n;
    }
    return (int)(p - out);
}

/* "%.{decimals}f" of x, not nan or infinite, at out; the characters written, or 0 as for general. */
static int fixed(char *out, double x, int decimals) {
    char *p = out;
    *p = '-'; /* kept by a negative value (no branch: signs are random in a column) */
    p += signbit(x) != 0;
    double s = fabs(x) * POW10[decimals], r;
    if (!(s < 4503599627370496.0) || !rounded(s, &r)) /* 2^52 */
        return 0;
    uint64_t whole, fraction;
    split((uint64_t)r, decimals, &whole, &fraction);
    int n = 1; /* digits before the point, at least one */
    while (n < 16 && whole >= POW10_INT[n])
        n++;
    put_digits(p, whole, n);
    p += n;
    if (decimals) {
        *p++ = '.';
        put_digits(p, fraction, decimals);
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
    const struct lconv *lc = localeconv();
    if (!lc || strcmp(lc->decimal_point, ".") != 0)
        return -1; /* snprintf, for the values it is given, would write another point; Python's % never does */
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
