"""Figures and terminal tables, made from result objects only."""
