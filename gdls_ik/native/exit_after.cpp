// gdls_ik.native._exit_after: end the process with a given exit code after a delay, from a thread of its own
// that never needs the GIL — a node's shutdown watchdog (gdls_ik.ros.runtime): rclpy's destroy_node has been
// seen to block in destroy_when_not_in_use while holding the GIL, where a Python timer thread can never run.
#include <pybind11/pybind11.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

namespace py = pybind11;

namespace {

// The longest delay taken (s): sleep_for converts the duration to the clock's integer nanoseconds, which
// overflows (undefined behaviour; seen to end the process at once) from ~9.2e9 s, and NaN converts to nothing.
constexpr double kMaxSeconds = 1e6;

// Cancelled before its time: the thread wakes, sees the flag and ends without touching the process.
class Watchdog {
   public:
    Watchdog(double seconds, int code, std::string message) : cancelled_(std::make_shared<std::atomic<bool>>(false)) {
        if (!(seconds >= 0.0 && seconds <= kMaxSeconds)) {  // also NaN
            char shown[32];
            std::snprintf(shown, sizeof shown, "%g", seconds);
            throw py::value_error(std::string("seconds must be within [0, 1e6], got ") + shown);
        }
        std::thread([seconds, code, message = std::move(message), cancelled = cancelled_] {
            std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
            if (cancelled->load()) return;
            std::fputs(message.c_str(), stderr);
            std::fflush(stderr);
            std::_Exit(code);
        }).detach();
    }
    void cancel() { cancelled_->store(true); }

   private:
    std::shared_ptr<std::atomic<bool>> cancelled_;
};

}  // namespace

PYBIND11_MODULE(_exit_after, m) {
    m.doc() = "A watchdog that ends the process with an exit code after a delay, from a thread without the GIL";
    py::class_<Watchdog>(m, "Watchdog")
        .def(py::init<double, int, std::string>(), py::arg("seconds"), py::arg("code"), py::arg("message") = "")
        .def("cancel", &Watchdog::cancel, "The process is not ended (the thread still sleeps out its time).");
}
