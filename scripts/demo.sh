echo "demo: stages are added as the issues land"; gateway --version
