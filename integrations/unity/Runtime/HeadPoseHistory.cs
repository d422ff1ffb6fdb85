using System.Collections.Generic;
using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// The head poses of the last frames, so that a sample stamped between two frames gets the
    /// head pose at its own time: positions interpolated linearly, rotations by slerp (exact for
    /// a head moving at constant velocity about a fixed axis between two frames).
    /// </summary>
    public sealed class HeadPoseHistory
    {
        struct Entry
        {
            public double time;
            public Vector3 position;
            public Quaternion rotation;
        }

        readonly List<Entry> entries = new List<Entry>();
        readonly double keepSeconds;

        /// <param name="keepSeconds">How far back poses are kept.</param>
        public HeadPoseHistory(double keepSeconds)
        {
            this.keepSeconds = keepSeconds;
        }

        /// <summary>Adds the pose of a frame at <paramref name="time"/> (not before the last one).</summary>
        public void Add(double time, Vector3 position, Quaternion rotation)
        {
            if (entries.Count > 0 && time <= entries[entries.Count - 1].time)
            {
                // Same frame twice (or a clock step back): the newer pose replaces the last.
                entries.RemoveAt(entries.Count - 1);
            }
            entries.Add(new Entry { time = time, position = position, rotation = rotation });
            int drop = 0;
            while (drop < entries.Count - 2 && entries[drop + 1].time < time - keepSeconds) drop++;
            if (drop > 0) entries.RemoveRange(0, drop);
        }

        /// <summary>
        /// The head pose at <paramref name="time"/>: interpolated between the frames around it,
        /// the newest frame's pose for up to <paramref name="holdSeconds"/> after it; false
        /// (pose unknown) before the oldest frame or later than that.
        /// </summary>
        public bool TryGet(double time, double holdSeconds, out Vector3 position, out Quaternion rotation)
        {
            position = Vector3.zero;
            rotation = Quaternion.identity;
            int n = entries.Count;
            if (n == 0 || double.IsNaN(time) || time < entries[0].time) return false;
            var last = entries[n - 1];
            if (time >= last.time)
            {
                if (time - last.time > holdSeconds) return false;
                position = last.position;
                rotation = last.rotation;
                return true;
            }
            int hi = 1;
            while (entries[hi].time < time) hi++;
            var a = entries[hi - 1];
            var b = entries[hi];
            if (time == b.time)
            {
                position = b.position;
                rotation = b.rotation;
                return true;
            }
            if (time == a.time)
            {
                position = a.position;
                rotation = a.rotation;
                return true;
            }
            float f = (float)((time - a.time) / (b.time - a.time));
            position = a.position + (b.position - a.position) * f;
            rotation = Quaternion.Slerp(a.rotation, b.rotation, f);
            return true;
        }
    }
}
