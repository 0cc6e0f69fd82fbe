name: morti
