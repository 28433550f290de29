"""Reports of a run: tables (CSV), QC figures and the HTML page."""
