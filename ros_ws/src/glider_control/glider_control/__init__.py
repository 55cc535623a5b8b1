"""Glide-path controller for the underwater glider."""
