"""Analysis of tidy result tables: statistics, tables and figures."""
