/* prm.hpp - C++17 wrapper of the model's C API (header-only; the C library does the work).
 *
 *   #include "prm.hpp"   // with the kit's folder (or include/<name>/ of its install) on the path
 *
 *   prm::Model model;                               // the configured parameters and limits
 *   prm::Controller ctl(params, theta_hat0);        // prm_controller_init; throws prm::error
 *   prm::Joints tau = ctl.step(model, X, Xdot, desired);           // throws prm::error
 *   std::error_code ec = ctl.step(model, X, Xdot, desired, tau);   // noexcept
 *
 * - Fixed-size arrays sized by prm_config.h: Pose (PRM_N_X: X, Xdot, a task-space force),
 *   Joints (PRM_N_Q: q, tau_a), Theta (PRM_N_THETA) and the row-major matrices.
 * - Model and Controller own the C structs (prm_model; prm_controller_params and _state): a
 *   Controller exists only initialised. They hold no resource (no heap, no handle), so they
 *   copy and move as values.
 * - Every call has two overloads: one returns the result and throws prm::error (a
 *   std::system_error carrying the prm_status) on a status other than PRM_OK; the other
 *   writes the result to its last arguments and returns a std::error_code (noexcept) whose
 *   category() is prm::category() and whose value() is the prm_status. A prm_status
 *   converts to a std::error_code (ec == PRM_ERR_NONFINITE), and the statuses of bad input
 *   (NULL, NONFINITE, DOMAIN, ...) compare equal to std::errc::invalid_argument.
 * - No heap in the step path: the arrays live on the caller's stack or in the objects; only
 *   an error's message (prm::error's what(), error_code::message()) allocates. Built without
 *   exceptions (-fno-exceptions), only the error_code overloads are declared.
 * - With a symbol prefix (prm-sync export --prefix left_), prm_prefix.h sets the namespace
 *   to the prefix's stem (left::Model), so two robots' wrappers link into one program.
 */
#ifndef PRM_HPP
#define PRM_HPP

#include <array>
#include <cstddef>
#include <string>
#include <system_error>

#include "prm_base.h"
#include "prm_control.h"

#ifndef PRM_CXX_NAMESPACE
#define PRM_CXX_NAMESPACE prm
#endif

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS) || defined(_CPPUNWIND)
#define PRM_CXX_EXCEPTIONS 1
#else
#define PRM_CXX_EXCEPTIONS 0
#endif

namespace PRM_CXX_NAMESPACE {

using real = prm_real;
inline constexpr std::size_t n_x = PRM_N_X;          // task coordinates
inline constexpr std::size_t n_q = PRM_N_Q;          // actuators
inline constexpr std::size_t n_theta = PRM_N_THETA;  // inertial (and actuator) parameters
inline constexpr std::size_t n_base = PRM_N_BASE;    // base parameters

using Pose = std::array<real, n_x>;       // X, Xdot, Xddot, a task-space force (PRM_N_X)
using Joints = std::array<real, n_q>;     // q, tau_a (PRM_N_Q)
using Theta = std::array<real, n_theta>;  // theta, theta_hat (PRM_N_THETA)
using Jacobian = std::array<real, n_q * n_x>;      // J0, row-major PRM_N_Q x PRM_N_X
using TaskMatrix = std::array<real, n_x * n_x>;    // M, C, row-major PRM_N_X x PRM_N_X
using Regressor = std::array<real, n_x * n_theta>;  // Y, row-major PRM_N_X x PRM_N_THETA

/* The desired motion at an instant: X_d, Xdot_d, Xddot_d. */
struct Motion {
    Pose X{}, Xdot{}, Xddot{};
};

/* The state after one period of the plant (Model::plant_step). */
struct PlantState {
    Pose X{}, Xdot{};
};

namespace detail {

class status_category final : public std::error_category {
public:
    const char *name() const noexcept override { return PRM_PREFIX "status"; }
    std::string message(int ev) const override { return prm_status_string(ev); }
    std::error_condition default_error_condition(int ev) const noexcept override
    {
        switch (ev) {
        case PRM_ERR_NULL:
        case PRM_ERR_NONFINITE:
        case PRM_ERR_DOMAIN:
            return std::errc::invalid_argument;
        case PRM_ERR_NONFINITE_OUTPUT:
            return std::errc::result_out_of_range;
        case PRM_ERR_UNSUPPORTED:
            return std::errc::function_not_supported;
        case PRM_ERR_INTERRUPTED:
            return std::errc::interrupted;
        default:
            return std::error_condition(ev, *this);
        }
    }
};

}  // namespace detail

/* The category of every prm_status (name "prm_status", or the prefix's). */
inline const std::error_category &category() noexcept
{
    static const detail::status_category instance;
    return instance;
}

}  // namespace PRM_CXX_NAMESPACE

/* A status as an error code (false, no error, for PRM_OK), so that a prm_status converts to
 * std::error_code (std::is_error_code_enum below): declared in prm_status's namespace, the
 * global one, where argument-dependent lookup finds it. */
inline std::error_code make_error_code(prm_status status) noexcept
{
    return {static_cast<int>(status), PRM_CXX_NAMESPACE::category()};
}

namespace std {
template <>
struct is_error_code_enum<prm_status> : true_type {};
}  // namespace std

namespace PRM_CXX_NAMESPACE {

#if PRM_CXX_EXCEPTIONS
/* A status other than PRM_OK, as an exception: what() is "<function>: <prm_status_string>". */
class error : public std::system_error {
public:
    error(prm_status status, const char *where)
        : std::system_error(::make_error_code(status), where), status_(status)
    {
    }
    prm_status status() const noexcept { return status_; }
    const char *status_string() const noexcept { return prm_status_string(status_); }

private:
    prm_status status_;
};

namespace detail {
inline void check(prm_status status, const char *where)
{
    if (status != PRM_OK) throw error(status, where);
}
}  // namespace detail
#endif

/* The constant part of the model (prm_model): parameters theta and validity limits. */
class Model {
public:
    /* The parameters and limits the code was generated with (prm_model_default). */
    Model() noexcept : model_(prm_model_default()) {}
    /* A model of given parameters and limits, used as given: every call checks them
     * (check() reports them at once). */
    explicit Model(const prm_model &model) noexcept : model_(model) {}

    const prm_model &c_model() const noexcept { return model_; }
    prm_model &c_model() noexcept { return model_; }
    Theta theta() const noexcept { return to_array<n_theta>(model_.theta); }
    void set_theta(const Theta &theta) noexcept
    {
        for (std::size_t i = 0; i < n_theta; ++i) model_.theta[i] = theta[i];
    }
    prm_limits &limits() noexcept { return model_.limits; }
    const prm_limits &limits() const noexcept { return model_.limits; }

    /* prm_check_model: usable limits and a finite theta. */
    [[nodiscard]] std::error_code check() const noexcept
    {
        return ::make_error_code(prm_check_model(&model_));
    }

    /* Limb lengths (actuated coordinates) q at the pose X. */
    [[nodiscard]] std::error_code inverse_kinematics(const Pose &X, Joints &q) const noexcept
    {
        prm_real s[3 * n_q];
        return ::make_error_code(prm_inverse_kinematics(&model_, X.data(), q.data(), s));
    }
    /* J0 = dq/dX at X (row-major PRM_N_Q x PRM_N_X). */
    [[nodiscard]] std::error_code jacobian(const Pose &X, Jacobian &J0) const noexcept
    {
        return ::make_error_code(prm_jacobian(&model_, X.data(), J0.data()));
    }
    /* The pose X with limb lengths q, by Gauss-Newton from X0. */
    [[nodiscard]] std::error_code forward_kinematics(const Joints &q, const Pose &X0,
                                                     Pose &X) const noexcept
    {
        return ::make_error_code(prm_forward_kinematics(&model_, q.data(), X0.data(), X.data(),
                                                        nullptr));
    }
    /* M(X), C(X, Xdot) and N(X) of F_X = M Xddot + C Xdot + N (theta: the model's). */
    [[nodiscard]] std::error_code mass_matrix(const Pose &X, TaskMatrix &M) const noexcept
    {
        return ::make_error_code(prm_mass_matrix(&model_, X.data(), nullptr, M.data()));
    }
    [[nodiscard]] std::error_code gravity(const Pose &X, Pose &N) const noexcept
    {
        return ::make_error_code(prm_gravity(&model_, X.data(), nullptr, nullptr, N.data()));
    }
    [[nodiscard]] std::error_code bias(const Pose &X, const Pose &Xdot, Pose &h) const noexcept
    {
        return ::make_error_code(prm_bias(&model_, X.data(), Xdot.data(), nullptr, nullptr,
                                          h.data()));
    }
    /* Xddot = M^-1 (F_X - C Xdot - N). */
    [[nodiscard]] std::error_code forward_dynamics(const Pose &X, const Pose &Xdot,
                                                   const Pose &F_X, Pose &Xddot) const noexcept
    {
        return ::make_error_code(prm_forward_dynamics(&model_, X.data(), Xdot.data(), F_X.data(),
                                                      nullptr, nullptr, Xddot.data()));
    }
    /* The minimum-norm actuator forces tau_a = J0 (J0^T J0)^-1 F_X. */
    [[nodiscard]] std::error_code actuator_forces(const Pose &X, const Pose &F_X,
                                                  Joints &tau_a) const noexcept
    {
        return ::make_error_code(prm_actuator_forces(&model_, X.data(), F_X.data(), tau_a.data(),
                                                     nullptr));
    }
    /* Y(X, Xdot, Xdot_r, Xddot_r) of u = Y theta (row-major PRM_N_X x PRM_N_THETA). */
    [[nodiscard]] std::error_code regressor(const Pose &X, const Pose &Xdot, const Pose &Xdot_r,
                                            const Pose &Xddot_r, Regressor &Y) const noexcept
    {
        return ::make_error_code(prm_regressor(&model_, X.data(), Xdot.data(), Xdot_r.data(),
                                               Xddot_r.data(), Y.data()));
    }
    /* One period dt of prm_simulate's plant (theta: the model's) with the actuator forces
     * tau and the task-space disturbance tau_d held (prm_plant_step). */
    [[nodiscard]] std::error_code plant_step(const Pose &X, const Pose &Xdot, const Joints &tau,
                                             const Pose &tau_d, real dt,
                                             PlantState &next) const noexcept
    {
        return ::make_error_code(prm_plant_step(&model_, X.data(), Xdot.data(), tau.data(),
                                                tau_d.data(), dt, next.X.data(), next.Xdot.data(),
                                                nullptr));
    }

#if PRM_CXX_EXCEPTIONS
    void check_or_throw() const { detail::check(prm_check_model(&model_), "prm_check_model"); }
    Joints inverse_kinematics(const Pose &X) const
    {
        Joints q;
        prm_real s[3 * n_q];
        detail::check(prm_inverse_kinematics(&model_, X.data(), q.data(), s),
                      "prm_inverse_kinematics");
        return q;
    }
    Jacobian jacobian(const Pose &X) const
    {
        Jacobian J0;
        detail::check(prm_jacobian(&model_, X.data(), J0.data()), "prm_jacobian");
        return J0;
    }
    Pose forward_kinematics(const Joints &q, const Pose &X0) const
    {
        Pose X;
        detail::check(prm_forward_kinematics(&model_, q.data(), X0.data(), X.data(), nullptr),
                      "prm_forward_kinematics");
        return X;
    }
    TaskMatrix mass_matrix(const Pose &X) const
    {
        TaskMatrix M;
        detail::check(prm_mass_matrix(&model_, X.data(), nullptr, M.data()), "prm_mass_matrix");
        return M;
    }
    Pose gravity(const Pose &X) const
    {
        Pose N;
        detail::check(prm_gravity(&model_, X.data(), nullptr, nullptr, N.data()), "prm_gravity");
        return N;
    }
    Pose bias(const Pose &X, const Pose &Xdot) const
    {
        Pose h;
        detail::check(prm_bias(&model_, X.data(), Xdot.data(), nullptr, nullptr, h.data()),
                      "prm_bias");
        return h;
    }
    Pose forward_dynamics(const Pose &X, const Pose &Xdot, const Pose &F_X) const
    {
        Pose Xddot;
        detail::check(prm_forward_dynamics(&model_, X.data(), Xdot.data(), F_X.data(), nullptr,
                                           nullptr, Xddot.data()),
                      "prm_forward_dynamics");
        return Xddot;
    }
    Joints actuator_forces(const Pose &X, const Pose &F_X) const
    {
        Joints tau_a;
        detail::check(prm_actuator_forces(&model_, X.data(), F_X.data(), tau_a.data(), nullptr),
                      "prm_actuator_forces");
        return tau_a;
    }
    Regressor regressor(const Pose &X, const Pose &Xdot, const Pose &Xdot_r,
                        const Pose &Xddot_r) const
    {
        Regressor Y;
        detail::check(prm_regressor(&model_, X.data(), Xdot.data(), Xdot_r.data(),
                                    Xddot_r.data(), Y.data()),
                      "prm_regressor");
        return Y;
    }
    PlantState plant_step(const Pose &X, const Pose &Xdot, const Joints &tau, const Pose &tau_d,
                          real dt) const
    {
        PlantState next;
        detail::check(prm_plant_step(&model_, X.data(), Xdot.data(), tau.data(), tau_d.data(),
                                     dt, next.X.data(), next.Xdot.data(), nullptr),
                      "prm_plant_step");
        return next;
    }
#endif

private:
    template <std::size_t N>
    static std::array<real, N> to_array(const prm_real *v) noexcept
    {
        std::array<real, N> out;
        for (std::size_t i = 0; i < N; ++i) out[i] = v[i];
        return out;
    }

    prm_model model_;
};

/* A desired trajectory (prm_trajectory: offsets and sine/cosine terms per coordinate). */
class Trajectory {
public:
    explicit Trajectory(const prm_trajectory &traj) noexcept : traj_(traj) {}
    const prm_trajectory &c_trajectory() const noexcept { return traj_; }

    /* X_d, Xdot_d, Xddot_d at time t (prm_trajectory_eval). */
    [[nodiscard]] std::error_code at(real t, Motion &desired) const noexcept
    {
        return ::make_error_code(prm_trajectory_eval(&traj_, t, desired.X.data(),
                                                     desired.Xdot.data(), desired.Xddot.data()));
    }
#if PRM_CXX_EXCEPTIONS
    Motion at(real t) const
    {
        Motion desired;
        detail::check(prm_trajectory_eval(&traj_, t, desired.X.data(), desired.Xdot.data(),
                                          desired.Xddot.data()),
                      "prm_trajectory_eval");
        return desired;
    }
#endif

private:
    prm_trajectory traj_;
};

/* An adaptive robust synchronous controller: its parameters and its state, initialised by
 * the constructor (prm_controller_init) and advanced by step (prm_controller_step), which
 * leaves the state unchanged on any error. */
class Controller {
public:
#if PRM_CXX_EXCEPTIONS
    /* Throws prm::error (PRM_ERR_DOMAIN, PRM_ERR_NONFINITE) for unusable parameters. */
    Controller(const prm_controller_params &params, const Theta &theta_hat0) : params_(params)
    {
        init_ = prm_controller_init(&params_, theta_hat0.data(), &state_);
        detail::check(init_, "prm_controller_init");
    }
#endif
    /* Without exceptions: ec receives the status; on an error the controller's step
     * refuses to run (it returns the same status) until reset succeeds. */
    Controller(const prm_controller_params &params, const Theta &theta_hat0,
               std::error_code &ec) noexcept
        : params_(params)
    {
        ec = reset(theta_hat0);
    }

    /* prm_controller_init again: the estimate back to theta_hat0, the integral to zero. */
    [[nodiscard]] std::error_code reset(const Theta &theta_hat0) noexcept
    {
        init_ = prm_controller_init(&params_, theta_hat0.data(), &state_);
        return ::make_error_code(init_);
    }

    /* One period of the control law: the actuator forces for the measured X, Xdot and the
     * desired motion. */
    [[nodiscard]] std::error_code step(const Model &model, const Pose &X, const Pose &Xdot,
                                       const Motion &desired, Joints &tau_a) noexcept
    {
        return ::make_error_code(step_status(model, X, Xdot, desired, tau_a));
    }
#if PRM_CXX_EXCEPTIONS
    Joints step(const Model &model, const Pose &X, const Pose &Xdot, const Motion &desired)
    {
        Joints tau_a;
        detail::check(step_status(model, X, Xdot, desired, tau_a), "prm_controller_step");
        return tau_a;
    }
#endif

    /* The signals (e, eps, e_star, S, u) of the last successful step. */
    const prm_controller_signals &signals() const noexcept { return signals_; }
    const prm_controller_state &state() const noexcept { return state_; }
    const prm_controller_params &params() const noexcept { return params_; }
    /* The parameters may change between steps (e.g. Gamma); each step checks them. */
    prm_controller_params &params() noexcept { return params_; }
    Theta theta_hat() const noexcept
    {
        Theta out;
        for (std::size_t i = 0; i < n_theta; ++i) out[i] = state_.theta_hat[i];
        return out;
    }

private:
    prm_status step_status(const Model &model, const Pose &X, const Pose &Xdot,
                           const Motion &desired, Joints &tau_a) noexcept
    {
        if (init_ != PRM_OK) return init_;
        return prm_controller_step(&model.c_model(), &params_, &state_, X.data(), Xdot.data(),
                                   desired.X.data(), desired.Xdot.data(), desired.Xddot.data(),
                                   tau_a.data(), &signals_);
    }

    prm_controller_params params_;
    prm_controller_state state_{};
    prm_controller_signals signals_{};
    prm_status init_ = PRM_ERR_DOMAIN;
};

}  // namespace PRM_CXX_NAMESPACE

#endif /* PRM_HPP */
