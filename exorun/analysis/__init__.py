"""exorun.analysis"""
