// Names of the tensor element types the checkpoint formats carry, shared by the readers and writers.
#pragma once

#include <c10/core/ScalarType.h>

#include <string>

namespace spade {

// "float32", "float16", "bfloat16", "float64", "int64", "int32", "int16", "int8", "uint8", "bool" ↔ at::ScalarType.
// Throws spade::Error on an unknown name or an unsupported type.
c10::ScalarType ScalarTypeFromName(const std::string& name);
std::string ScalarTypeName(c10::ScalarType type);

}  // namespace spade
