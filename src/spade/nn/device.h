// Device and precision handling in one place, so the same code builds against Debian's CPU LibTorch 1.13 and a
// CUDA-enabled LibTorch 2.x (the API differences are confined to device.cc).
#pragma once

#include <c10/core/Device.h>
#include <c10/core/ScalarType.h>

#include <string>

namespace spade {

// "cpu", "cuda", "cuda:1". Throws when the device is unknown or CUDA is not available in this build/machine.
c10::Device ParseDevice(const std::string& name);
// Waits for all queued work on the device (no-op on CPU): needed for honest timings.
void SynchronizeDevice(const c10::Device& device);
enum class Precision { kFloat32, kBFloat16, kFloat16 };
Precision ParsePrecision(const std::string& name);  // "fp32", "bf16", "fp16"
const char* PrecisionName(Precision precision);
// fp32 → Float, bf16 → BFloat16, fp16 → Half; fp16 on CPU is refused (LibTorch 1.13 lacks the kernels).
c10::ScalarType NetworkDtype(Precision precision, const c10::Device& device);
bool CudaAvailable();

}  // namespace spade
