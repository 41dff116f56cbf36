# slant::slog — recording format (slog.md). Owned by the slog work.
