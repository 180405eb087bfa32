// Test support: writing small clips to disk (PGM sequences, MJPG AVI) for the tracker's tests.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

namespace reenact_test {

// A fresh directory under /tmp for one test's files.
inline std::string temp_dir(const std::string& name) {
  std::string tmpl = "/tmp/reenact_" + name + "_XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed");
  return std::string(buf.data());
}

// Binary PGM (P5), 8 bit; `grey` is CV_32F in [0, 1] or CV_8U.
inline void write_pgm(const std::string& path, const cv::Mat& grey) {
  cv::Mat g8;
  if (grey.type() == CV_8U)
    g8 = grey;
  else
    grey.convertTo(g8, CV_8U, 255.0);
  std::ofstream f(path, std::ios::binary);
  f << "P5\n" << g8.cols << " " << g8.rows << "\n255\n";
  for (int y = 0; y < g8.rows; ++y) f.write(reinterpret_cast<const char*>(g8.ptr(y)), g8.cols);
}

inline std::string frame_path(const std::string& dir, int i) {
  char name[64];
  std::snprintf(name, sizeof name, "/frame_%04d.pgm", i);
  return dir + name;
}

// Writes frames as dir/frame_%04d.pgm; returns the pattern to open.
inline std::string write_sequence(const std::string& dir, const std::vector<cv::Mat>& frames) {
  for (std::size_t i = 0; i < frames.size(); ++i) write_pgm(frame_path(dir, int(i)), frames[i]);
  return dir + "/frame_%04d.pgm";
}

inline std::string write_avi(const std::string& path, const std::vector<cv::Mat>& frames, double fps = 24) {
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                    cv::Size(frames[0].cols, frames[0].rows), false);
  if (!w.isOpened()) throw std::runtime_error("cannot write " + path);
  for (const cv::Mat& f : frames) {
    cv::Mat g8;
    f.convertTo(g8, CV_8U, 255.0);
    w.write(g8);
  }
  return path;
}

}  // namespace reenact_test
