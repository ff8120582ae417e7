// A restricted pickle virtual machine for PyTorch state dicts, and the small pickle writer torch.save's layout
// needs. No LibTorch here: tensors come out as references (storage key, offset, sizes, strides) that
// torch_checkpoint.cc turns into at::Tensor.
//
// Accepted: protocols 2-5 binary opcodes a state_dict uses (containers, ints, floats, strings, bytes, booleans,
// None, memo, marks, REDUCE, BUILD, BINPERSID, FRAME). Accepted globals, and nothing else:
//   collections.OrderedDict, torch._utils._rebuild_tensor_v2, torch._utils._rebuild_parameter,
//   torch.{Float,Half,BFloat16,Double,Long,Int,Short,Char,Byte,Bool}Storage.
// Any other global is refused when it is read ("refusing global os.system in <file>: a state_dict never needs
// it"), so no code is ever called. Limits on nesting depth, memo size, stack size and string sizes bound the
// memory a hostile file can claim; a container
// cannot be changed once it is inside another (the pickler always fills a container before its parent takes it),
// so a file can neither build cycles nor grow a nested container past the depth limit after the check. Every problem throws spade::Error naming the file and the byte offset.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace spade {

struct PickleValue;
using PickleValuePtr = std::shared_ptr<PickleValue>;

// A persistent id ('storage', torch.<T>Storage, key, location, numel): one raw storage in the archive.
struct PickleStorage {
  std::string dtype;     // "float32", "float16", "bfloat16", "float64", "int64", "int32", "int16", "int8",
                         // "uint8", "bool"
  std::string key;       // the archive entry data/<key>
  std::string location;  // e.g. "cpu"
  int64_t numel = 0;     // elements (not bytes)
};

// torch._utils._rebuild_tensor_v2(storage, offset, size, stride, requires_grad, hooks): a strided view.
struct PickleTensor {
  std::shared_ptr<const PickleStorage> storage;
  int64_t storage_offset = 0;  // in elements
  std::vector<int64_t> sizes;
  std::vector<int64_t> strides;  // in elements
  bool requires_grad = false;
  bool is_parameter = false;  // wrapped by torch._utils._rebuild_parameter
};

struct PickleValue {
  enum class Type { kNone, kBool, kInt, kFloat, kString, kBytes, kTuple, kList, kDict, kGlobal, kStorage, kTensor };
  Type type = Type::kNone;
  bool boolean = false;
  int64_t integer = 0;
  double real = 0.0;
  std::string text;                                      // kString, kBytes; kGlobal: "module.name"
  std::vector<PickleValuePtr> items;                     // kTuple, kList
  std::vector<std::pair<PickleValuePtr, PickleValuePtr>> entries;  // kDict, in insertion order
  std::unordered_map<std::string, size_t> string_index;  // kDict: string key → position in entries
  bool ordered = false;                                  // kDict made by collections.OrderedDict
  PickleValuePtr state;                                  // kDict: attributes set by BUILD (e.g. _metadata)
  std::shared_ptr<const PickleStorage> storage;          // kStorage
  std::shared_ptr<const PickleTensor> tensor;            // kTensor
  int depth = 0;                                         // nesting depth (scalars 0)
  bool frozen = false;  // inside a container (or a BUILD state): never mutated again, so depth stays exact and
                        // no cycle can form

  // kDict with a string key: the value, or nullptr.
  PickleValuePtr Get(const std::string& key) const;
  const char* TypeName() const;
};

struct UnpickleLimits {
  int max_depth = 100;                 // container nesting
  size_t max_memo = 1u << 22;          // memo entries
  size_t max_stack = 1u << 22;         // stack and mark-stack entries
  size_t max_string_bytes = 1u << 26;  // one string or bytes object (64 MiB)
  size_t max_dims = 64;                // tensor dimensions
  size_t max_values = 1u << 21;        // values created in all (a state dict of 10k tensors needs ~150k)
};

// Runs the pickle in `data` and returns its result. `name` (the file) goes into every error message.
PickleValuePtr Unpickle(std::string_view data, const std::string& name, const UnpickleLimits& limits = {});

// Emits pickle protocol 2 opcodes the way Python's pickler does for a state dict.
class PickleWriter {
 public:
  PickleWriter();  // writes PROTO 2
  // GLOBAL module\nname\n the first time (memoized), BINGET afterwards.
  void Global(const std::string& module, const std::string& name);
  void Mark();
  void EmptyTuple();
  void Tuple();  // TUPLE from the last mark
  void EmptyDict();
  void SetItems();  // SETITEMS from the last mark
  void Reduce();
  void Build();
  void BinPersId();
  void String(const std::string& text);  // BINUNICODE
  void Int(int64_t value);               // BININT1 / BININT2 / BININT / LONG1, the shortest
  void Bool(bool value);
  void None();
  // Writes STOP and returns the pickle's bytes.
  std::string Finish();

 private:
  std::string out_;
  std::unordered_map<std::string, uint32_t> global_memo_;
  uint32_t next_memo_ = 0;
};

}  // namespace spade
