namespace btfz { const char* format_version() { return BTFZ_VERSION_STRING; } }
