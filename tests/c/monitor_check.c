/*
 * C test program for the roaguard monitor's C ABI (built and run by
 * tests/tests/c_abi.rs with the system cc).
 *
 *   monitor_check CERT_FILE FINGERPRINT_HEX DIGEST_HEX TAMPERED_FILE TRAJECTORY_FILE
 *
 * DIGEST_HEX: CERT_FILE's certificate digest (as `roaguard verify` prints it).
 * TAMPERED_FILE: CERT_FILE with a field copied from the model changed (valid CRC), which
 * must not load for the model's fingerprint.
 * TRAJECTORY_FILE: one state per line, n numbers separated by spaces (C99 hex floats or
 * decimal). For each line prints "f64_verdict f32_verdict v_ratio p_ratio v_ratio_f32"
 * (ratios with 17 significant digits, so the Rust side can compare bit for bit), then a final line
 * "done N". Exits non-zero on any self-check failure (messages on stderr).
 */
#include "roaguard_monitor.h"

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;
#define EXPECT(cond)                                                              \
    do {                                                                          \
        if (!(cond)) {                                                            \
            fprintf(stderr, "%s:%d: expectation failed: %s\n", __FILE__, __LINE__, #cond); \
            failures++;                                                           \
        }                                                                         \
    } while (0)

static roaguard_monitor_t mon; /* static storage: zero-initialised = not loaded */

/* Reads a whole file into buf; non-zero on failure. */
static int read_file(const char *path, uint8_t *buf, size_t cap, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        perror(path);
        return 1;
    }
    *len = fread(buf, 1, cap, f);
    fclose(f);
    return 0;
}

int main(int argc, char **argv) {
    if (argc != 6) {
        fprintf(stderr, "usage: %s CERT FINGERPRINT_HEX DIGEST_HEX TAMPERED TRAJECTORY\n", argv[0]);
        return 2;
    }
    static uint8_t buf[65536];
    static uint8_t tampered[65536];
    size_t len = 0, tampered_len = 0;
    if (read_file(argv[1], buf, sizeof buf, &len) || read_file(argv[4], tampered, sizeof tampered, &tampered_len)) {
        return 2;
    }
    uint64_t fp = strtoull(argv[2], NULL, 16);
    uint64_t digest = strtoull(argv[3], NULL, 16);

    /* The header and the library agree on the storage sizes. */
    EXPECT(roaguard_monitor_storage_bytes() == sizeof(roaguard_monitor_t));
    EXPECT(roaguard_guard_storage_bytes() == sizeof(roaguard_guard_t));

    /* Not loaded: every check is INVALID, properties are neutral. */
    double zero[8] = {0};
    roaguard_check_t c;
    memset(&c, 0xff, sizeof c);
    EXPECT(roaguard_monitor_check(&mon, zero, 2, &c) == ROAGUARD_INVALID);
    EXPECT(c.verdict == ROAGUARD_INVALID && isnan(c.v_ratio));
    EXPECT(roaguard_monitor_dim(&mon) == 0);
    EXPECT(isnan(roaguard_monitor_gamma(&mon)));
    EXPECT(roaguard_monitor_leaves_box(&mon) == -1);

    /* NULL pointers. */
    EXPECT(roaguard_monitor_load_unverified(NULL, buf, len, 0, 0) == ROAGUARD_E_NULL);
    EXPECT(roaguard_monitor_load_unverified(&mon, NULL, len, 0, 0) == ROAGUARD_E_NULL);
    EXPECT(roaguard_monitor_check(NULL, zero, 2, NULL) == ROAGUARD_INVALID);

    /* Corrupted, truncated and mismatched certificates are refused and change nothing. */
    static uint8_t bad[65536];
    memcpy(bad, buf, len);
    bad[len / 2] ^= 0x10;
    EXPECT(roaguard_monitor_load_unverified(&mon, bad, len, 0, 0) == ROAGUARD_E_CRC_MISMATCH);
    EXPECT(roaguard_monitor_load_unverified(&mon, buf, 3, 0, 0) == ROAGUARD_E_TRUNCATED);
    EXPECT(roaguard_monitor_load_unverified(&mon, buf, len - 1, 0, 0) == ROAGUARD_E_TRUNCATED);
    EXPECT(roaguard_monitor_load_unverified(&mon, buf, len + 1, 0, 0) == ROAGUARD_E_LENGTH_MISMATCH);
    EXPECT(roaguard_monitor_load_unverified(&mon, buf, len, 1, fp ^ 1) == ROAGUARD_E_MODEL_MISMATCH);
    /* A field copied from the model changed, CRC recomputed: not bound to the model. */
    EXPECT(roaguard_monitor_load_unverified(&mon, tampered, tampered_len, 1, fp) == ROAGUARD_E_MODEL_MISMATCH);
    EXPECT(roaguard_monitor_load_pinned(&mon, tampered, tampered_len, fp, digest) ==
           ROAGUARD_E_DIGEST_MISMATCH);
    EXPECT(roaguard_monitor_load_pinned(&mon, buf, len, fp, digest ^ 1) == ROAGUARD_E_DIGEST_MISMATCH);
    EXPECT(roaguard_monitor_load_pinned(&mon, buf, len, fp ^ 1, digest) == ROAGUARD_E_MODEL_MISMATCH);
    EXPECT(roaguard_monitor_dim(&mon) == 0);
    EXPECT(strcmp(roaguard_error_message(ROAGUARD_E_CRC_MISMATCH),
                  "certificate CRC mismatch (corrupted)") == 0);

    int rc = roaguard_monitor_load_pinned(&mon, buf, len, fp, digest);
    if (rc != ROAGUARD_OK) {
        fprintf(stderr, "load failed: %s\n", roaguard_error_message(rc));
        return 1;
    }
    size_t n = roaguard_monitor_dim(&mon);
    EXPECT(n >= 1 && n <= 8);
    EXPECT(roaguard_monitor_fingerprint(&mon) == fp);
    EXPECT(roaguard_monitor_leaves_box(&mon) == 0 || roaguard_monitor_leaves_box(&mon) == 1);
    /* A failed reload keeps the loaded certificate. */
    EXPECT(roaguard_monitor_load_unverified(&mon, bad, len, 0, 0) == ROAGUARD_E_CRC_MISMATCH);
    EXPECT(roaguard_monitor_dim(&mon) == n);

    /* Wrong length and NaN. */
    EXPECT(roaguard_monitor_check(&mon, zero, n + 1, NULL) == ROAGUARD_INVALID);
    double nan_state[8] = {0};
    nan_state[0] = NAN;
    EXPECT(roaguard_monitor_check(&mon, nan_state, n, NULL) == ROAGUARD_INVALID);

    /* Guard: latches on INVALID, alarm after 3 frames. */
    roaguard_guard_t g;
    memset(&g, 0, sizeof g);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_INSIDE) == ROAGUARD_GUARD_LATCHED);
    EXPECT(roaguard_guard_init(&g, 3, 2) == ROAGUARD_OK);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_OUTSIDE) == ROAGUARD_GUARD_PENDING);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_OUTSIDE) == ROAGUARD_GUARD_PENDING);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_OUTSIDE) == ROAGUARD_GUARD_ALARM);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_INSIDE) == ROAGUARD_GUARD_ALARM);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_INSIDE) == ROAGUARD_GUARD_NOMINAL);
    EXPECT(roaguard_guard_update(&g, 42) == ROAGUARD_GUARD_LATCHED);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_INSIDE) == ROAGUARD_GUARD_LATCHED);
    roaguard_guard_reset(&g);
    EXPECT(roaguard_guard_update(&g, ROAGUARD_INSIDE) == ROAGUARD_GUARD_NOMINAL);

    /* The recorded trajectory. */
    FILE *t = fopen(argv[5], "r");
    if (!t) {
        perror(argv[5]);
        return 2;
    }
    long frames = 0;
    for (;;) {
        double x[8];
        float x32[8];
        size_t i;
        for (i = 0; i < n; i++) {
            if (fscanf(t, "%lf", &x[i]) != 1) break;
            x32[i] = (float)x[i];
        }
        if (i < n) break;
        roaguard_check_t c64, c32;
        int v64 = roaguard_monitor_check(&mon, x, n, &c64);
        int v32 = roaguard_monitor_check_f32(&mon, x32, n, &c32);
        EXPECT(v64 == c64.verdict && v32 == c32.verdict);
        printf("%d %d %.17g %.17g %.17g\n", v64, v32, c64.v_ratio, c64.p_ratio, c32.v_ratio);
        frames++;
    }
    fclose(t);
    printf("done %ld\n", frames);
    roaguard_monitor_unload(&mon);
    EXPECT(roaguard_monitor_check(&mon, zero, n, NULL) == ROAGUARD_INVALID);
    if (failures) {
        fprintf(stderr, "%d expectation(s) failed\n", failures);
        return 1;
    }
    return 0;
}
