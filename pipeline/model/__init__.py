"""Contact model (kernels, closed forms, fit of xi) and the crawling solver."""
