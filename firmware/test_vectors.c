/* Checks vlc_encode against the shared test vectors: test_vectors FILE.json ...
 * Each file holds "vertices_mm" (4 x 3 integers), "luminaire_id" and "chips" (a string of 0/1).
 * Prints one line per file and "N passed, N failed"; exits non-zero on any failure. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vlc_frame.h"

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    long size;
    char *text;
    if (!f) {
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = malloc((size_t)size + 1u);
    if (text && fread(text, 1, (size_t)size, f) != (size_t)size) {
        free(text);
        text = NULL;
    }
    if (text) {
        text[size] = '\0';
    }
    fclose(f);
    return text;
}

/* Reads `count` integers after "key": skipping brackets, commas and spaces. */
static int read_ints(const char *text, const char *key, long *out, int count)
{
    const char *p = strstr(text, key);
    int k;
    if (!p) {
        return 0;
    }
    p += strlen(key);
    for (k = 0; k < count; ++k) {
        char *end;
        while (*p && strchr("\": ,[]\n\r\t", *p)) {
            ++p;
        }
        out[k] = strtol(p, &end, 10);
        if (end == p) {
            return 0;
        }
        p = end;
    }
    return 1;
}

static int check(const char *path)
{
    char *text = read_file(path);
    long values[12], id;
    int32_t vertices[4][3];
    uint8_t chips[VLC_FRAME_CHIPS];
    const char *expected;
    int k, ok = 0;
    if (!text) {
        printf("%s: cannot read\n", path);
        return 0;
    }
    if (read_ints(text, "\"vertices_mm\"", values, 12) && read_ints(text, "\"luminaire_id\"", &id, 1) &&
        (expected = strstr(text, "\"chips\"")) != NULL && (expected = strchr(expected + 7, '"')) != NULL) {
        ++expected;
        for (k = 0; k < 12; ++k) {
            vertices[k / 3][k % 3] = (int32_t)values[k];
        }
        if (vlc_encode((const int32_t(*)[3])vertices, (uint16_t)id, chips) == VLC_OK) {
            ok = 1;
            for (k = 0; k < (int)VLC_FRAME_CHIPS; ++k) {
                if (expected[k] != (char)('0' + chips[k])) {
                    ok = 0;
                    break;
                }
            }
            ok = ok && expected[VLC_FRAME_CHIPS] == '"';
        }
    }
    printf("%s: %s\n", path, ok ? "ok" : "MISMATCH");
    free(text);
    return ok;
}

int main(int argc, char **argv)
{
    int k, passed = 0, failed = 0;
    for (k = 1; k < argc; ++k) {
        if (check(argv[k])) {
            ++passed;
        } else {
            ++failed;
        }
    }
    printf("%d passed, %d failed\n", passed, failed);
    return failed == 0 && passed > 0 ? 0 : 1;
}
