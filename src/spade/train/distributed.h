// Data-parallel process groups for `spade train`: rendezvous through PyTorch c10d's TCPStore (rank 0 hosts it),
// a configuration check, and a ProcessGroupGloo (CPU) behind the Communicator interface (train/communicator.h).
// Only distributed.cc includes c10d; a LibTorch or system without Gloo headers builds a stub that throws.
//
// Rendezvous (ConnectProcessGroup):
//   1. TCPStore at master_addr:master_port: rank 0 listens and waits for world_size − 1 clients, the others
//      connect; both within timeout_s, else an error naming ADDR:PORT.
//   2. Every rank publishes FNV-1a-64(world size + config text) and compares all of them: a mismatch fails on
//      every rank with the ranks that differ.
//   3. ProcessGroupGloo over a PrefixStore, timeout_s per collective: a rank that died or hangs makes the others
//      fail with spade::Error within timeout_s instead of hanging.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include "spade/train/communicator.h"

namespace spade {

struct DistributedOptions {
  int world_size = 1;                     // processes in the group (WORLD_SIZE, else SLURM_NTASKS)
  int rank = 0;                           // this process, 0 .. world_size − 1 (RANK, else SLURM_PROCID)
  std::string master_addr = "127.0.0.1";  // host of rank 0, which serves the store (MASTER_ADDR)
  int master_port = 29500;                // TCP port of the store (MASTER_PORT)
  double timeout_s = 60.0;                // rendezvous and every collective, seconds (SPADE_DIST_TIMEOUT)
  std::string backend = "auto";           // "gloo", "nccl" (CUDA builds with NCCL only) or "auto" (gloo here)
  std::string interface;                  // network interface Gloo binds (GLOO_SOCKET_IFNAME); "" = the one
                                          // that reaches master_addr (loopback for 127.0.0.1)
  // Throws spade::Error naming the bad field.
  void Check() const;
};

// The options from environment variables (unset ones keep their defaults); env: name → value, e.g. from
// CurrentEnvironment(). Throws naming the variable when a value is not a number.
DistributedOptions DistributedOptionsFromEnvironment(const std::map<std::string, std::string>& env);
std::map<std::string, std::string> CurrentEnvironment();
// "ADDR:PORT" into master_addr and master_port (an IPv6 address in brackets: "[::1]:29500").
void ParseMasterAddress(const std::string& text, DistributedOptions* options);

// Whether this build can make a process group for the backend ("gloo", "nccl" or "auto").
bool DistributedBackendAvailable(const std::string& backend);

// Joins the group (see the top of this file). config_text: what must be equal on every rank (e.g. the
// options JSON without machine-local fields). Throws spade::Error on a timeout, an unreachable store or a
// configuration mismatch.
std::shared_ptr<Communicator> ConnectProcessGroup(const DistributedOptions& options, const std::string& config_text);

// FNV-1a 64-bit hash of text, as 16 hex digits.
std::string ConfigFingerprint(const std::string& text);

}  // namespace spade
