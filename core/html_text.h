#pragma once
// Text for self-contained HTML pages: escaping and base64 (for images
// inlined as data URIs). Shared by pipeline/'s report.html and summary.html
// and locate/'s report.html.

#include <string>
#include <string_view>

namespace geoalign {

std::string HtmlEscape(std::string_view text);
std::string Base64Encode(std::string_view bytes);

}  // namespace geoalign
