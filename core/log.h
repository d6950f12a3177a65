#pragma once
// Levelled logging through a sink the application installs. Library code
// logs; only the application decides where (if anywhere) it goes.

#include <functional>
#include <string>

namespace geoalign {

enum class LogLevel : int { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3, kOff = 4 };

using LogSink = std::function<void(LogLevel, const std::string&)>;

// Replaces the sink (default: none, messages are dropped). Thread-safe.
void SetLogSink(LogSink sink);
void SetLogLevel(LogLevel min_level);
LogLevel GetLogLevel();
void Log(LogLevel level, const std::string& message);

inline void LogDebug(const std::string& m) { Log(LogLevel::kDebug, m); }
inline void LogInfo(const std::string& m) { Log(LogLevel::kInfo, m); }
inline void LogWarning(const std::string& m) { Log(LogLevel::kWarning, m); }

const char* LogLevelName(LogLevel level);

}  // namespace geoalign
