#include "spade/train/dataset.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <thread>
#include <utility>

#include "spade/geometry/random.h"
#include "spade/geometry/sparse_raster.h"
#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/io/image_header.h"
#include "spade/io/image_io.h"
#include "spade/io/sparse_io.h"
#include "spade/util/check.h"
#include "spade/util/statistics.h"
#include "spade/util/string_util.h"

namespace spade {

namespace fs = std::filesystem;

std::uint64_t RandomBelow(TrainRng& rng, std::uint64_t n) {
  SPADE_CHECK(n >= 1, "RandomBelow: n must be >= 1");
  const std::uint64_t limit = ~std::uint64_t{0} - (~std::uint64_t{0} % n);
  std::uint64_t x;
  do {
    x = rng();
  } while (x >= limit);
  return x % n;
}

namespace {
// Keeps k of the points chosen at random, in their original order.
void KeepRandom(std::vector<SparsePoint>* points, size_t k, TrainRng& rng) {
  if (k >= points->size()) return;
  std::vector<size_t> idx(points->size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  for (size_t i = 0; i < k; ++i) std::swap(idx[i], idx[i + RandomBelow(rng, idx.size() - i)]);
  idx.resize(k);
  std::sort(idx.begin(), idx.end());
  std::vector<SparsePoint> kept;
  kept.reserve(k);
  for (size_t i : idx) kept.push_back((*points)[i]);
  *points = std::move(kept);
}
}  // namespace

SparsePoints AugmentSparse(const SparsePoints& points, const SparseAugmentOptions& options, TrainRng& rng) {
  options.Check();
  SparsePoints out;
  out.frame = points.frame;
  for (const SparsePoint& p : points.points)
    if (p.depth_m <= options.max_depth_m) out.points.push_back(p);
  if (options.max_points > 0) KeepRandom(&out.points, static_cast<size_t>(options.max_points), rng);
  if (!out.points.empty() && options.keep_fraction < 1) {
    const size_t k = std::max<size_t>(1, static_cast<size_t>(std::floor(options.keep_fraction * out.points.size())));
    KeepRandom(&out.points, k, rng);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------------- TartanAir

void TartanAirOptions::Check() const {
  sparse.Check();
  SPADE_CHECK(!points_frame.Empty(), "TartanAirOptions.points_frame must not be empty");
  SPADE_CHECK(min_points >= 0, "TartanAirOptions.min_points must be >= 0");
}

TartanAirDataset::TartanAirDataset(const std::string& root, const TartanAirOptions& options)
    : root_(root), options_(options) {
  options.Check();
  SPADE_CHECK(fs::is_directory(root), "TartanAir: folder ", root, " does not exist");
  std::vector<fs::path> image_dirs;
  for (auto it = fs::recursive_directory_iterator(root, fs::directory_options::follow_directory_symlink);
       it != fs::recursive_directory_iterator(); ++it) {
    if (it->is_directory() && it->path().filename() == "image_left") image_dirs.push_back(it->path());
  }
  std::sort(image_dirs.begin(), image_dirs.end());
  const std::string suffix = "_left.png";
  for (const fs::path& dir : image_dirs) {
    const fs::path depth_dir = dir.parent_path() / "depth_left";
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string n = e.path().filename().string();
      if (n.size() > suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0)
        names.push_back(n.substr(0, n.size() - suffix.size()));
    }
    std::sort(names.begin(), names.end());
    const std::string rel = fs::relative(dir.parent_path(), root).generic_string();
    for (const std::string& id : names) {
      Frame f;
      f.id = rel + "/" + id;
      f.image = (dir / (id + "_left.png")).string();
      f.depth = (depth_dir / (id + "_left_depth.npy")).string();
      f.features = (dir / (id + "_left_features_filtered.txt")).string();
      if (!fs::exists(f.depth) || !fs::exists(f.features)) {
        ++skipped_incomplete_;
        continue;
      }
      if (options_.check_point_counts && options_.min_points > 0) {
        const SparsePoints p = ReadSparsePoints(f.features, options_.points_frame);
        long long n = 0;
        for (const SparsePoint& q : p.points) n += q.depth_m <= options_.sparse.max_depth_m;
        if (n < options_.min_points) {
          ++skipped_few_points_;
          continue;
        }
      }
      frames_.push_back(std::move(f));
    }
  }
  SPADE_CHECK(!frames_.empty(), "TartanAir: no usable frame under ", root, " (expected <scene>/<Easy|Hard>/Pxxx/",
              "image_left/<id>_left.png with depth_left/<id>_left_depth.npy and <id>_left_features_filtered.txt; ",
              skipped_incomplete_, " incomplete, ", skipped_few_points_, " with fewer than ", options_.min_points,
              " points)");
}

TrainSample TartanAirDataset::Get(size_t index, TrainRng& rng) const {
  SPADE_CHECK(index < frames_.size(), "TartanAir: index ", index, " out of range (", frames_.size(), " frames)");
  const Frame& f = frames_[index];
  TrainSample s;
  s.id = f.id;
  s.image = ReadRgbImage(f.image);
  s.depth = ReadDepth(f.depth);
  s.sparse = AugmentSparse(ReadSparsePoints(f.features, options_.points_frame), options_.sparse, rng);
  return s;
}

std::string TartanAirDataset::Describe() const {
  return StrCat("TartanAir ", root_, ": ", frames_.size(), " frames (", skipped_few_points_, " skipped with < ",
                options_.min_points, " points, ", skipped_incomplete_, " incomplete)");
}

// ---------------------------------------------------------------------------------------------------- frame list

void FrameListOptions::Check() const {
  sparse.Check();
  SPADE_CHECK(!points_frame.Empty(), "FrameListOptions.points_frame must not be empty");
}

struct FrameListDataset::Impl {
  std::string list;
  FrameListOptions options;
  std::vector<FrameEntry> frames;
};

FrameListDataset::FrameListDataset(const std::string& list_path, const FrameListOptions& options) {
  options.Check();
  auto impl = std::make_shared<Impl>();
  impl->list = list_path;
  impl->options = options;
  impl->frames = ReadFrameList(list_path, options.root);
  for (const FrameEntry& e : impl->frames)
    SPADE_CHECK(!e.gt.empty() && !e.sparse.empty(), "frame list ", list_path, ": frame ", e.id,
                " needs rgb, gt and sparse files for training");
  // A missing file would stop the run at the batch that holds it, hours in.
  const MissingListFiles missing =
      FindMissingListFiles(impl->frames, list_path, options.root, ListField::kRequired, ListField::kRequired);
  SPADE_CHECK(missing.frames == 0, missing.message, " (training needs every frame's rgb, gt and sparse files)");
  const size_t probed = std::min(impl->frames.size(), FrameListOptions::kFramesCheckedAtStart);
  std::string points_warning, gt_warning;
  size_t misplaced = 0, without_gt = 0;
  for (size_t i = 0; i < probed; ++i) {
    const FrameEntry& e = impl->frames[i];
    const ImageSize image = ReadRgbImage(e.rgb).size;  // decoded: EXIF orientation applied, as Get() reads it
    const DepthMap gt = ReadDepth(e.gt);
    // Transposed against its own image: this frame is unusable whatever the others are.
    CheckFrameFits(gt.size, image, "ground truth", StrCat(list_path, ": line ", e.line, ": ", e.gt));
    long long usable = 0;
    for (size_t p = 0; p < gt.depth_m.size(); ++p) {
      usable += gt.valid[p] && gt.depth_m[p] > options.gt_min_m && gt.depth_m[p] < options.gt_max_m;
    }
    if (usable == 0 && ++without_gt == 1) {
      std::vector<double> valid;
      for (size_t p = 0; p < gt.depth_m.size(); ++p) {
        if (gt.valid[p]) valid.push_back(gt.depth_m[p]);
      }
      gt_warning = StrCat("line ", e.line, ": ", e.gt, ": ",
                          valid.empty() ? std::string("no valid pixel") : StrCat("median ", Median(std::move(valid)), " m"));
    }
    SparseReadOptions read;
    read.image_size = image;
    SparseRejections rejections;
    SparseReadReport report;
    ReadSparsePoints(e.sparse, options.points_frame, read, &rejections, &report);
    const std::string w = SparseFrameWarning(report, rejections, image);
    if (!w.empty()) {
      ++misplaced;
      if (points_warning.empty()) points_warning = StrCat(e.sparse, ": ", w);
    }
  }
  // Every checked frame without usable ground truth (one far or empty frame trains as a zero loss, harmlessly).
  SPADE_CHECK(without_gt < probed, list_path, ": none of the first ", probed, " frames has ground-truth depth in (",
              options.gt_min_m, ", ", options.gt_max_m, ") m (first: ", gt_warning, "): the loss would see no pixel. ",
              "Millimetres? The ground truth must be metres (or raise gt_max_m)");
  // Every checked frame's points look like another frame's: points_frame is wrong for this list (one odd frame
  // is not reason enough to stop).
  SPADE_CHECK(misplaced == 0 || misplaced < probed, list_path, ": the first ", probed, " frames' points do not fit ",
              "points_frame ", options.points_frame.ToString(), " (first: ", points_warning, "); set train_data."
              "points_frame (val_data.points_frame) in the config to the frame the points were measured in");
  impl_ = impl;
}

size_t FrameListDataset::Size() const { return impl_->frames.size(); }

TrainSample FrameListDataset::Get(size_t index, TrainRng& rng) const {
  SPADE_CHECK(index < impl_->frames.size(), "frame list: index ", index, " out of range");
  const FrameEntry& e = impl_->frames[index];
  TrainSample s;
  s.id = e.id;
  s.image = ReadRgbImage(e.rgb);
  s.depth = ReadDepth(e.gt);
  s.sparse = AugmentSparse(ReadSparsePoints(e.sparse, impl_->options.points_frame), impl_->options.sparse, rng);
  return s;
}

std::string FrameListDataset::Describe() const {
  return StrCat("frame list ", impl_->list, ": ", impl_->frames.size(), " frames");
}

// ---------------------------------------------------------------------------------------------------- synthetic

SyntheticDataset::SyntheticDataset(const SyntheticSceneOptions& base, size_t count, const SparseAugmentOptions& sparse)
    : base_(base), count_(count), sparse_(sparse) {
  base.Check();
  sparse.Check();
  SPADE_CHECK(count > 0, "synthetic data set: count must be > 0");
}

TrainSample SyntheticDataset::Get(size_t index, TrainRng& rng) const {
  SPADE_CHECK(index < count_, "synthetic: index ", index, " out of range (", count_, " scenes)");
  SyntheticSceneOptions o = base_;
  o.seed = SeedFor("synthetic", base_.seed + index);
  SyntheticScene scene = GenerateSyntheticScene(o);
  TrainSample s;
  s.id = StrCat("synthetic/", base_.seed, "/", index);
  s.image = std::move(scene.image);
  s.depth = std::move(scene.depth);
  s.sparse = AugmentSparse(scene.sparse, sparse_, rng);
  return s;
}

std::string SyntheticDataset::Describe() const {
  return StrCat("synthetic: ", count_, " scenes of ", base_.size.ToString(), ", seed ", base_.seed);
}

// ---------------------------------------------------------------------------------------------------- batches

void LoaderOptions::Check() const {
  SPADE_CHECK(batch_size >= 1, "LoaderOptions.batch_size must be >= 1, got ", batch_size);
  SPADE_CHECK(chunks_per_step >= 1, "LoaderOptions.chunks_per_step must be >= 1, got ", chunks_per_step);
  SPADE_CHECK(chunks_taken >= 1, "LoaderOptions.chunks_taken must be >= 1, got ", chunks_taken);
  SPADE_CHECK(first_chunk >= 0 && first_chunk + chunks_taken <= chunks_per_step, "LoaderOptions.first_chunk ",
              first_chunk, " + chunks_taken ", chunks_taken, " must not exceed chunks_per_step ", chunks_per_step);
  SPADE_CHECK(num_workers >= 1 && num_workers <= kMaxNumWorkers, "LoaderOptions.num_workers must be in 1..",
              kMaxNumWorkers, ", got ", num_workers);
  SPADE_CHECK(prefetch_batches >= 1 && prefetch_batches <= kMaxPrefetchBatches,
              "LoaderOptions.prefetch_batches must be in 1..", kMaxPrefetchBatches, ", got ", prefetch_batches);
  SPADE_CHECK(gt_min_m >= 0 && gt_min_m < gt_max_m, "LoaderOptions.gt_min_m/gt_max_m must satisfy 0 <= min < max");
  preprocess.Check();
  SPADE_CHECK(preprocess.mode == PreprocessMode::kFixed, "LoaderOptions.preprocess must be the fixed-size mode");
}

std::uint64_t SampleSeed(std::uint64_t seed, std::int64_t epoch, std::int64_t position) {
  SplitMix64 mix(seed ^ (static_cast<std::uint64_t>(epoch) * 0xD1B54A32D192ED03ull));
  const std::uint64_t a = mix.Next();
  SplitMix64 mix2(a ^ (static_cast<std::uint64_t>(position) * 0x9E3779B97F4A7C15ull));
  return mix2.Next();
}

std::vector<size_t> EpochOrder(size_t n, std::uint64_t seed, std::int64_t epoch, bool shuffle) {
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  if (!shuffle) return order;
  SplitMix64 rng(SampleSeed(seed, epoch, -1));
  for (size_t i = n; i > 1; --i) std::swap(order[i - 1], order[rng.Below(i)]);
  return order;
}

std::int64_t BatchesPerEpoch(size_t dataset_size, int batch_size) {
  SPADE_CHECK(batch_size >= 1, "batch size must be >= 1");
  const auto n = static_cast<std::int64_t>(dataset_size / static_cast<size_t>(batch_size));
  SPADE_CHECK(n >= 1, "the data set has ", dataset_size, " samples, fewer than one batch of ", batch_size);
  return n;
}

TrainBatch MakeBatch(const std::vector<TrainSample>& samples, const LoaderOptions& options) {
  SPADE_CHECK(!samples.empty(), "MakeBatch: no sample");
  TrainBatch b;
  std::vector<at::Tensor> images;
  std::vector<SparsePoints> sparse;
  const ImageSize gt_size = samples[0].depth.size;
  std::vector<float> inv(static_cast<size_t>(samples.size()) * gt_size.NumPixels(), 0.0f);
  std::vector<std::uint8_t> valid(inv.size(), 0);
  for (size_t i = 0; i < samples.size(); ++i) {
    const TrainSample& s = samples[i];
    SPADE_CHECK(s.depth.size == gt_size, "batch: ground truth of ", s.id, " is ", s.depth.size.ToString(),
                " but of ", samples[0].id, " ", gt_size.ToString(), "; a batch needs one size");
    images.push_back(PreprocessImage(s.image, options.preprocess));
    sparse.push_back(s.sparse);
    const size_t off = i * static_cast<size_t>(gt_size.NumPixels());
    for (size_t p = 0; p < static_cast<size_t>(gt_size.NumPixels()); ++p) {
      const float d = s.depth.depth_m[p];
      if (s.depth.valid[p] && d > options.gt_min_m && d < options.gt_max_m) {
        inv[off + p] = 1.0f / d;
        valid[off + p] = 1;
      }
    }
    b.ids.push_back(s.id);
    b.gt.push_back(s.depth);
  }
  const auto n = static_cast<int64_t>(samples.size());
  b.image = at::cat(images, 0);
  b.sparse_m = RasterizeSparseBatch(sparse, options.preprocess.fixed_size, nullptr);
  b.gt_inverse = at::from_blob(inv.data(), {n, 1, gt_size.height, gt_size.width}, at::kFloat).clone();
  b.gt_valid = at::from_blob(valid.data(), {n, 1, gt_size.height, gt_size.width}, at::kByte).to(at::kBool);
  return b;
}

struct BatchLoader::Impl {
  const Dataset* dataset = nullptr;
  LoaderOptions options;
  std::int64_t epoch = 0;
  std::int64_t num_batches = 0;
  std::vector<size_t> order;
  std::mutex mutex;
  std::condition_variable cv;
  std::int64_t next_to_start = 0;    // next batch index a worker will claim
  std::int64_t next_to_return = 0;   // next batch index Next() hands out
  std::map<std::int64_t, TrainBatch> ready;
  std::exception_ptr error;        // of the earliest batch that failed, error_batch
  std::int64_t error_batch = std::numeric_limits<std::int64_t>::max();
  bool stop = false;
  std::vector<std::thread> workers;

  // Tells the workers to stop and waits for them (a joinable std::thread must not be destroyed: std::terminate).
  void StopWorkers() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      stop = true;
    }
    cv.notify_all();
    for (std::thread& t : workers) t.join();
    workers.clear();
  }

  // Item k: chunk first_chunk + k % chunks_taken of step k / chunks_taken.
  TrainBatch Build(std::int64_t k) {
    const std::int64_t step = k / options.chunks_taken;
    const int chunk = options.first_chunk + static_cast<int>(k % options.chunks_taken);
    std::vector<TrainSample> samples;
    for (int j = 0; j < options.batch_size; ++j) {
      const std::int64_t position = (step * options.chunks_per_step + chunk) * options.batch_size + j;
      TrainRng rng(SampleSeed(options.seed, epoch, position));
      samples.push_back(dataset->Get(order[static_cast<size_t>(position)], rng));
    }
    TrainBatch b = MakeBatch(samples, options);
    b.epoch = epoch;
    b.batch_index = step;
    b.chunk = chunk;
    return b;
  }

  void Work() {
    for (;;) {
      std::int64_t k;
      {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait(lock, [&] {
          return stop || error || next_to_start >= num_batches ||
                 next_to_start < next_to_return + options.prefetch_batches;
        });
        if (stop || error || next_to_start >= num_batches) return;
        k = next_to_start++;
      }
      try {
        TrainBatch b = Build(k);
        std::lock_guard<std::mutex> lock(mutex);
        ready.emplace(k, std::move(b));
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (k < error_batch) {  // the earlier batches were claimed before k: they still come, in order
          error = std::current_exception();
          error_batch = k;
        }
      }
      cv.notify_all();
    }
  }
};

BatchLoader::BatchLoader(const Dataset& dataset, const LoaderOptions& options, std::int64_t epoch,
                         std::int64_t first_batch)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->dataset = &dataset;
  impl_->options = options;
  impl_->epoch = epoch;
  const std::int64_t steps = BatchesPerEpoch(dataset.Size(), options.batch_size * options.chunks_per_step);
  SPADE_CHECK(first_batch >= 0 && first_batch <= steps, "BatchLoader: first batch ", first_batch,
              " outside the epoch's ", steps, " batches");
  impl_->num_batches = steps * options.chunks_taken;
  impl_->order = EpochOrder(dataset.Size(), options.seed, epoch, options.shuffle);
  impl_->next_to_start = impl_->next_to_return = first_batch * options.chunks_taken;
  try {
    impl_->workers.reserve(static_cast<size_t>(options.num_workers));
    for (int i = 0; i < options.num_workers; ++i) impl_->workers.emplace_back([this] { impl_->Work(); });
  } catch (const std::exception& e) {
    // std::thread throws std::system_error when the system refuses a thread (thread or memory limits): stop the
    // ones that started, since the destructor does not run when the constructor throws.
    const size_t started = impl_->workers.size();
    impl_->StopWorkers();
    SPADE_THROW("could not start ", options.num_workers, " data-loader threads (", started,
                " started; lower num_workers): ", e.what());
  }
}

BatchLoader::~BatchLoader() { impl_->StopWorkers(); }

std::int64_t BatchLoader::NumBatches() const { return impl_->num_batches; }

bool BatchLoader::Next(TrainBatch* batch) {
  std::unique_lock<std::mutex> lock(impl_->mutex);
  if (impl_->next_to_return >= impl_->num_batches) return false;
  // A failed batch is reported when its turn comes: the batches before it (already claimed by workers) first.
  impl_->cv.wait(lock, [&] {
    return impl_->ready.count(impl_->next_to_return) > 0 ||
           (impl_->error && impl_->next_to_return >= impl_->error_batch);
  });
  if (impl_->ready.count(impl_->next_to_return) == 0) std::rethrow_exception(impl_->error);
  auto it = impl_->ready.find(impl_->next_to_return);
  *batch = std::move(it->second);
  impl_->ready.erase(it);
  ++impl_->next_to_return;
  lock.unlock();
  impl_->cv.notify_all();
  return true;
}

}  // namespace spade
