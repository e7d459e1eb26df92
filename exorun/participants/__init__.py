"""exorun.participants"""
