"""Shared plumbing: input checks, ``.npz`` + JSON files, the shipped data folders."""
