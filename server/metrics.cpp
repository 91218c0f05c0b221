#include "server/metrics.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace lensroom::server {

namespace {

std::string number(double v) {
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  if (std::isnan(v)) return "NaN";
  if (v == std::floor(v) && std::fabs(v) < 1e15) return std::to_string(static_cast<long long>(v));
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

std::string labelText(const MetricLabels& labels, const std::string& le = "") {
  if (labels.empty() && le.empty()) return "";
  std::string s = "{";
  for (const auto& [k, v] : labels) {
    if (s.size() > 1) s += ",";
    s += k + "=\"" + escapeLabelValue(v) + "\"";
  }
  if (!le.empty()) s += std::string(s.size() > 1 ? "," : "") + "le=\"" + le + "\"";
  return s + "}";
}

const char* typeName(Metrics::Type t) {
  switch (t) {
    case Metrics::Type::Counter:
      return "counter";
    case Metrics::Type::Gauge:
      return "gauge";
    case Metrics::Type::Histogram:
      return "histogram";
  }
  return "untyped";
}

}  // namespace

std::string escapeLabelValue(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '"') {
      out += "\\\"";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

std::vector<double> Metrics::secondsBuckets() {
  return {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30};
}

void Metrics::declare(const std::string& name, Type type, const std::string& help,
                      std::vector<double> bucketBounds) {
  std::lock_guard<std::mutex> lock(mutex_);
  Family& f = families_[name];
  f.type = type;
  f.help = help;
  std::sort(bucketBounds.begin(), bucketBounds.end());
  f.bounds = std::move(bucketBounds);
}

Metrics::Family& Metrics::family(const std::string& name, Type type) {
  auto it = families_.find(name);
  if (it == families_.end() || it->second.type != type)
    throw std::logic_error("metric " + name + " is not declared as a " + typeName(type));
  return it->second;
}

void Metrics::add(const std::string& name, const MetricLabels& labels, double by) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = families_.find(name);
  if (it == families_.end() || it->second.type == Type::Histogram)
    throw std::logic_error("metric " + name + " is not a declared counter or gauge");
  it->second.series[labels].value += by;
}

void Metrics::set(const std::string& name, const MetricLabels& labels, double value) {
  std::lock_guard<std::mutex> lock(mutex_);
  family(name, Type::Gauge).series[labels].value = value;
}

void Metrics::observe(const std::string& name, const MetricLabels& labels, double value) {
  std::lock_guard<std::mutex> lock(mutex_);
  Family& f = family(name, Type::Histogram);
  Series& s = f.series[labels];
  if (s.buckets.empty()) s.buckets.assign(f.bounds.size(), 0);
  const auto at = std::lower_bound(f.bounds.begin(), f.bounds.end(), value);
  if (at != f.bounds.end()) ++s.buckets[static_cast<std::size_t>(at - f.bounds.begin())];
  s.sum += value;
  ++s.count;
}

double Metrics::value(const std::string& name, const MetricLabels& labels) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto f = families_.find(name);
  if (f == families_.end()) return 0;
  auto s = f->second.series.find(labels);
  return s == f->second.series.end() ? 0 : s->second.value;
}

std::string Metrics::text() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string out;
  for (const auto& [name, f] : families_) {
    out += "# HELP " + name + " " + f.help + "\n";
    out += "# TYPE " + name + " " + typeName(f.type) + "\n";
    if (f.type != Type::Histogram) {
      for (const auto& [labels, s] : f.series)
        out += name + labelText(labels) + " " + number(s.value) + "\n";
      continue;
    }
    for (const auto& [labels, s] : f.series) {
      std::uint64_t cumulative = 0;
      for (std::size_t i = 0; i < f.bounds.size(); ++i) {
        cumulative += s.buckets[i];
        out += name + "_bucket" + labelText(labels, number(f.bounds[i])) + " " +
               std::to_string(cumulative) + "\n";
      }
      out += name + "_bucket" + labelText(labels, "+Inf") + " " + std::to_string(s.count) + "\n";
      out += name + "_sum" + labelText(labels) + " " + number(s.sum) + "\n";
      out += name + "_count" + labelText(labels) + " " + std::to_string(s.count) + "\n";
    }
  }
  return out;
}

std::uint64_t residentMemoryBytes() {
  std::ifstream f("/proc/self/statm");
  std::uint64_t size = 0, resident = 0;
  if (!(f >> size >> resident)) return 0;
  return resident * static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
}

}  // namespace lensroom::server
