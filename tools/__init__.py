"""Developer tools of the checkout (see tools/README.md); not part of the installed package."""
