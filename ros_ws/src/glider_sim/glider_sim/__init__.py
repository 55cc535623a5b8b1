"""Simulator of the Leonard and Graver (2001) underwater glider."""
