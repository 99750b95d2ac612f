/*
 * roaguard_monitor.h - C interface of the roaguard envelope monitor.
 *
 * Link with libroaguard_monitor_capi.a (cargo build -p roaguard-monitor-capi --release;
 * on a Linux host also -lpthread -ldl -lm). Kept in sync with monitor/capi/src/lib.rs by
 * the C test program tests/c/monitor_check.c, which the test suite compiles against this
 * header and runs.
 *
 * Use:
 *   static roaguard_monitor_t mon;            // zeroed: "not loaded"
 *   int rc = roaguard_monitor_load_pinned(&mon, buf, len, MODEL_FINGERPRINT, CERT_DIGEST);
 *   if (rc != ROAGUARD_OK) report(roaguard_error_message(rc));
 *   ...every frame:
 *   roaguard_check_t c;
 *   if (roaguard_monitor_check(&mon, x, n, &c) != ROAGUARD_INSIDE) ...;
 *
 * Rules:
 *   - No allocation: all storage is the caller's. Zero it before the first load.
 *   - A failed load leaves the storage unchanged (a loaded certificate stays in effect).
 *   - Zero is never good news: verdict 0 is INVALID, guard state 0 is LATCHED.
 *   - NULL pointers are accepted everywhere (error or INVALID), nothing panics or aborts.
 *   - States are physical: the model's state order and units (not shifted, not scaled).
 *   - Not thread-safe for concurrent load and check of the same storage; concurrent checks
 *     of a loaded monitor are fine (they only read).
 */
#ifndef ROAGUARD_MONITOR_H
#define ROAGUARD_MONITOR_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Storage sizes (bytes); roaguard_*_storage_bytes() return the library's values. */
#define ROAGUARD_MONITOR_STORAGE_BYTES 16384
#define ROAGUARD_GUARD_STORAGE_BYTES 16

/* Caller-provided storage, 8-byte aligned. Treat as opaque. */
typedef struct {
    _Alignas(8) unsigned char opaque[ROAGUARD_MONITOR_STORAGE_BYTES];
} roaguard_monitor_t;

typedef struct {
    _Alignas(8) unsigned char opaque[ROAGUARD_GUARD_STORAGE_BYTES];
} roaguard_guard_t;

/* Verdict codes. */
#define ROAGUARD_INVALID 0         /* NaN/inf input, wrong length, or not loaded */
#define ROAGUARD_INSIDE 1          /* inside {V <= gamma}, rounding errors accounted for */
#define ROAGUARD_OUTSIDE 2         /* V > gamma (minus the rounding-error bound) */
#define ROAGUARD_OUT_OF_VALIDITY 3 /* outside the model's validity box */

/* One check's result. */
typedef struct {
    int32_t verdict; /* a verdict code */
    double v_ratio;  /* V(z) / gamma as computed; NaN when INVALID */
    double p_ratio;  /* x'Nx / beta as computed (x shifted to trim); NaN when INVALID */
} roaguard_check_t;

/* Load error codes (0 is success). */
#define ROAGUARD_OK 0
#define ROAGUARD_E_NULL (-1)
#define ROAGUARD_E_TRUNCATED (-2)
#define ROAGUARD_E_BAD_MAGIC (-3)
#define ROAGUARD_E_UNSUPPORTED_VERSION (-4)
#define ROAGUARD_E_LENGTH_MISMATCH (-5)
#define ROAGUARD_E_CRC_MISMATCH (-6)
#define ROAGUARD_E_MALFORMED (-7)
#define ROAGUARD_E_DIMENSION_MISMATCH (-8)
#define ROAGUARD_E_NON_FINITE (-9)
#define ROAGUARD_E_INVALID_LEVEL (-10)
#define ROAGUARD_E_NOT_CERTIFIED (-11)
#define ROAGUARD_E_MODEL_MISMATCH (-12)
#define ROAGUARD_E_NO_VALIDITY_BOX (-13)
#define ROAGUARD_E_TOO_MANY_MONOMIALS (-14)
#define ROAGUARD_E_ERROR_BOUND_OVERFLOW (-15)
#define ROAGUARD_E_MISALIGNED (-16)
#define ROAGUARD_E_SINGULAR_TRANSFORM (-17)
#define ROAGUARD_E_DIGEST_MISMATCH (-18)
#define ROAGUARD_E_NON_CANONICAL (-19)
#define ROAGUARD_E_OTHER (-99)

/* Guard state codes. */
#define ROAGUARD_GUARD_LATCHED 0 /* an INVALID frame was seen; until roaguard_guard_reset */
#define ROAGUARD_GUARD_NOMINAL 1
#define ROAGUARD_GUARD_PENDING 2 /* not inside, for fewer than raise_after frames */
#define ROAGUARD_GUARD_ALARM 3   /* not inside for raise_after frames, not yet cleared */

/* Loads a certificate file's bytes TRUSTING ITS CLAIMS: V, gamma, T, N and beta are not
 * checked, so an edited file (gamma raised, CRC recomputed) loads. For tools; flight software
 * uses roaguard_monitor_load_pinned. check_fingerprint != 0: the certificate must be bound
 * to the model with this fingerprint (`roaguard models` prints it); the fingerprint is
 * recomputed from the file's name, states, units, trim and validity box, so a file with
 * any of them changed is refused (ROAGUARD_E_MODEL_MISMATCH). Returns ROAGUARD_OK or an
 * error code. */
int32_t roaguard_monitor_load_unverified(roaguard_monitor_t *m, const uint8_t *bytes, size_t len,
                                         int32_t check_fingerprint, uint64_t fingerprint);
/* As roaguard_monitor_load_unverified with the fingerprint checked, and the file must be the one
 * `roaguard verify` proved: its certificate digest (verify prints it) must be `digest`
 * (else ROAGUARD_E_DIGEST_MISMATCH). Every field the monitor reads is then proved or
 * bound to the model. */
int32_t roaguard_monitor_load_pinned(roaguard_monitor_t *m, const uint8_t *bytes, size_t len,
                                     uint64_t fingerprint, uint64_t digest);
/* Marks the storage as not loaded. */
void roaguard_monitor_unload(roaguard_monitor_t *m);

/* Checks a physical state x[0..n] in double (or single) precision; returns the verdict
 * code and, when out != NULL, writes the verdict and margins there. */
int32_t roaguard_monitor_check(const roaguard_monitor_t *m, const double *x, size_t n,
                               roaguard_check_t *out);
int32_t roaguard_monitor_check_f32(const roaguard_monitor_t *m, const float *x, size_t n,
                                   roaguard_check_t *out);

/* Properties of the loaded certificate (0 / NaN when not loaded). */
size_t roaguard_monitor_dim(const roaguard_monitor_t *m);
double roaguard_monitor_gamma(const roaguard_monitor_t *m);
double roaguard_monitor_beta(const roaguard_monitor_t *m);
uint64_t roaguard_monitor_fingerprint(const roaguard_monitor_t *m);
/* What the certificate is about: ROAGUARD_MODEL_POLYNOMIAL (the claims hold for a polynomial
   model), ROAGUARD_MODEL_EXACT_EQUATIONS (for the model's own equations, inside the validity
   box); -1 when not loaded. Covered by the model fingerprint. */
#define ROAGUARD_MODEL_POLYNOMIAL 0
#define ROAGUARD_MODEL_EXACT_EQUATIONS 1
int32_t roaguard_monitor_model_kind(const roaguard_monitor_t *m);
/* 1 when the loaded certificate's set provably reaches outside its validity box (a point of
   {x'Nx <= beta} lies outside it: there the claim is about the polynomial model only, and a
   trajectory from a state called inside may leave the box), 0 when not shown to (`roaguard
   verify` decides whether it is inside); -1 when not loaded. */
int32_t roaguard_monitor_leaves_box(const roaguard_monitor_t *m);

size_t roaguard_monitor_storage_bytes(void);
size_t roaguard_guard_storage_bytes(void);

/* Static NUL-terminated strings. */
const char *roaguard_error_message(int32_t code);
const char *roaguard_verdict_name(int32_t verdict);

/* Debounce guard: ALARM after raise_after consecutive frames not INSIDE, cleared after
 * clear_after consecutive INSIDE frames (0 acts as 1); INVALID latches. */
int32_t roaguard_guard_init(roaguard_guard_t *g, uint16_t raise_after, uint16_t clear_after);
int32_t roaguard_guard_update(roaguard_guard_t *g, int32_t verdict);
void roaguard_guard_reset(roaguard_guard_t *g);

#ifdef __cplusplus
}
#endif

#endif /* ROAGUARD_MONITOR_H */
