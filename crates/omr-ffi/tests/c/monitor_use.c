/*
 * Calls every omr_monitor4_* function (float and double) through the header, so that the
 * link of tests/it/monitor.rs pulls each one in: against the release staticlib it must link
 * and exit 0; against the link-check one it shows which panic sites the monitor leaves.
 * A body rolling forward at a steady 0.3 m/s on four mecanum wheels, nothing commanded but
 * the probe; the exit code is the number of unexpected statuses.
 */
#include <stddef.h>
#include <stdint.h>

#include "omr.h"

#define MONITOR_USE(T, S, SUF)                                                                  \
    static int monitor_use_##SUF(void) {                                                        \
        static omr_monitor4_##SUF mon;                                                          \
        static omr_wheels4_##SUF wheels;                                                        \
        static uint8_t state[S];                                                                \
        omr_monitor_config_##SUF cfg = omr_monitor_config_##SUF##_new((T)90, (T)7);             \
        omr_verdict4_##SUF verdict;                                                             \
        const char *field = NULL;                                                               \
        uint8_t failed[4];                                                                      \
        size_t n = 0;                                                                           \
        int bad = 0;                                                                            \
        int k;                                                                                  \
        bad += omr_wheels4_##SUF##_mecanum((T)0.25, (T)0.22, (T)0.0762, (T)7, &wheels, &field) \
               != OMR_OK;                                                                       \
        bad += omr_monitor4_##SUF##_init(&mon, &cfg, &wheels, &field) != OMR_OK;                \
        for (k = 0; k < 1000; k++) {                                                            \
            T v[3] = {(T)0.3, (T)0, (T)0};                                                      \
            T w[4];                                                                             \
            T t[4] = {(T)0, (T)0, (T)0, (T)0};                                                  \
            int i;                                                                              \
            for (i = 0; i < 4; i++) w[i] = (T)(0.3 / 0.0762);                                   \
            bad += omr_monitor4_##SUF##_probe(&mon, &wheels, t, t) != OMR_OK;                   \
            bad += omr_monitor4_##SUF##_update(&mon, v, w, t, (T)0.001, &verdict) != OMR_OK;    \
            if (verdict.newly_failed >= 0) bad += 100;                                          \
        }                                                                                       \
        bad += omr_monitor4_##SUF##_failed(&mon, failed) != OMR_OK;                             \
        bad += failed[0] + failed[1] + failed[2] + failed[3];                                   \
        bad += omr_monitor4_##SUF##_clear(&mon, 1) != OMR_OK;                                   \
        bad += omr_monitor4_##SUF##_skip(&mon) != OMR_OK;                                       \
        bad += omr_monitor4_##SUF##_save(&mon, state, sizeof state, &n) != OMR_OK;              \
        bad += n != S;                                                                          \
        bad += omr_monitor4_##SUF##_load(&mon, state, n) != OMR_OK;                             \
        state[20] ^= 1;                                                                         \
        bad += omr_monitor4_##SUF##_load(&mon, state, n) != OMR_STATE_BAD_CRC;                  \
        bad += omr_monitor4_##SUF##_reset(&mon) != OMR_OK;                                      \
        bad += omr_monitor4_##SUF##_update(NULL, NULL, NULL, NULL, (T)0.001, NULL)              \
               != OMR_BAD_POINTER;                                                              \
        cfg.baseline_time = cfg.observer_time;                                                  \
        bad += omr_monitor4_##SUF##_init(&mon, &cfg, &wheels, &field)                           \
               != OMR_CONFIG_OUT_OF_RANGE;                                                      \
        bad += field == NULL;                                                                   \
        return bad;                                                                             \
    }

MONITOR_USE(float, OMR_MONITOR4_F32_STATE_BYTES, f32)
MONITOR_USE(double, OMR_MONITOR4_F64_STATE_BYTES, f64)

int main(void) {
    int bad = monitor_use_f32() + monitor_use_f64();
    return bad > 125 ? 125 : bad;
}
