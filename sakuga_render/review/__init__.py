"""Review outputs: motion graphs, contact sheets, side-by-side preview movies and timesheets."""
