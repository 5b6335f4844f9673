// A C++ wrapper of the C ABI: the controller's storage is a member, the constructor
// initialises it, nothing throws (build with -fno-exceptions), and a controller that
// failed to initialise refuses every call instead of touching uninitialised storage.
// Compiled as C++17 and run by crates/omr-ffi/tests/it/cpp_example.rs.
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "omr.h"

namespace omr {

// One f32, K = 25 controller. Neither copyable nor movable: firmware keeps it in one place
// (a static, or a member of a longer-lived object).
class ControllerF32K25 {
  public:
    explicit ControllerF32K25(const omr_config_f32 &cfg) noexcept
        : status_(omr_f32k25_init(&storage_, &cfg, &field_)) {}
    // omr needs no teardown (no allocation, no handles); wipe the adapted state anyway so
    // a stale controller cannot be read back.
    ~ControllerF32K25() { std::memset(&storage_, 0, sizeof storage_); }
    ControllerF32K25(const ControllerF32K25 &) = delete;
    ControllerF32K25 &operator=(const ControllerF32K25 &) = delete;
    ControllerF32K25(ControllerF32K25 &&) = delete;
    ControllerF32K25 &operator=(ControllerF32K25 &&) = delete;

    bool ok() const noexcept { return status_ == OMR_OK; }
    omr_status status() const noexcept { return status_; }
    // The refused config field, or nullptr.
    const char *field() const noexcept { return field_; }

    omr_faults step(const omr_input_f32 &in, float dt, omr_output_f32 &out) noexcept {
        if (!ok()) return OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER;
        return omr_f32k25_step(&storage_, &in, dt, &out);
    }

    omr_status save(std::uint8_t (&buf)[OMR_F32K25_STATE_BYTES], std::size_t &written) const noexcept {
        if (!ok()) return OMR_BAD_POINTER;
        return omr_f32k25_save(&storage_, buf, sizeof buf, &written);
    }

    omr_status load(const std::uint8_t *buf, std::size_t len) noexcept {
        if (!ok()) return OMR_BAD_POINTER;
        return omr_f32k25_load(&storage_, buf, len);
    }

    omr_status reset() noexcept { return ok() ? omr_f32k25_reset(&storage_) : OMR_BAD_POINTER; }

  private:
    omr_f32k25 storage_;
    const char *field_ = nullptr;
    omr_status status_;
};

}  // namespace omr

int main() {
    int failures = 0;
    auto check = [&failures](bool ok, const char *what) {
        std::printf("%s: %s\n", ok ? "ok" : "FAILED", what);
        if (!ok) ++failures;
    };

    omr_config_f32 cfg = omr_config_f32_paper();
    static omr::ControllerF32K25 ctrl(cfg);
    check(ctrl.ok() && ctrl.field() == nullptr, "the paper config initialises");

    omr_config_f32 bad = cfg;
    bad.pd_enabled = 1;
    bad.pd.kv[2] = -1.0f;
    {
        omr::ControllerF32K25 refused(bad);
        check(refused.status() == OMR_CONFIG_NEGATIVE, "a negative pd.kv is refused as negative");
        check(refused.field() != nullptr && std::strcmp(refused.field(), "pd.kv") == 0, "the refusal names pd.kv");
        omr_input_f32 in{};
        omr_output_f32 out{};
        check(refused.step(in, 0.001f, out) == (OMR_FAULT_REJECTED | OMR_FAULT_BAD_POINTER),
              "a refused controller refuses to step");
    }

    // Regulate a unit point mass towards x = 0.1 m for 2 s.
    float x = 0.0f, vx = 0.0f;
    omr_output_f32 out{};
    for (int k = 0; k < 2000; ++k) {
        omr_input_f32 in{};
        in.q[0] = x;
        in.v[0] = vx;
        in.q_d[0] = 0.1f;
        const omr_faults f = ctrl.step(in, 0.001f, out);
        if (f & OMR_FAULT_REJECTED) {
            check(false, "a closed-loop step was rejected");
            break;
        }
        vx += out.tau[0] * 0.001f;
        x += vx * 0.001f;
    }
    std::printf("x after 2 s: %.6f m, ||W|| = %.6f N\n", static_cast<double>(x), static_cast<double>(out.w_norm));
    check(x > 0.05f && x < 0.15f && out.w_norm > 0.0f, "the loop moves towards the target and the weights adapt");

    static std::uint8_t state[OMR_F32K25_STATE_BYTES];
    std::size_t n = 0;
    check(ctrl.save(state, n) == OMR_OK && n == OMR_F32K25_STATE_BYTES, "save writes OMR_F32K25_STATE_BYTES");
    {
        omr::ControllerF32K25 copy(cfg);
        check(copy.load(state, n) == OMR_OK, "the state loads into a second controller");
        omr_input_f32 in{};
        in.q_d[0] = 0.1f;
        omr_output_f32 a{}, b{};
        ctrl.step(in, 0.001f, a);
        copy.step(in, 0.001f, b);
        check(std::memcmp(&a.tau, &b.tau, sizeof a.tau) == 0, "both step identically after the load");
        state[n / 2] ^= 1u;
        check(copy.load(state, n) == OMR_STATE_BAD_CRC, "a corrupt state is refused by its CRC");
    }
    check(ctrl.reset() == OMR_OK, "reset");
    std::printf("omr %s: %d failure(s)\n", omr_version(), failures);
    return failures == 0 ? 0 : 1;
}
