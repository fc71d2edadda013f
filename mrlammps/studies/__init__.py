"""Studies built from many runs: condition matrices (``sweep``), error against run time
(``converge``), the stability subset (``stability``), runs side by side (``compare``) and the
study reports (``report``)."""
