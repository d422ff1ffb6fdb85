using System.Collections.Generic;
using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// One eye tracker sample in the head frame: Unity's axes (x right, y up, z forward,
    /// left-handed), metres. The head pose at <see cref="time"/> comes from the recorder.
    /// </summary>
    public struct GazeSample
    {
        /// <summary>Seconds on the recorder's clock (<c>Time.unscaledTimeAsDouble</c>); a provider
        /// converts its device clock to it.</summary>
        public double time;
        /// <summary>The eye (or cyclopean eye) position relative to the head, in metres.</summary>
        public Vector3 eyeOrigin;
        /// <summary>The gaze direction in the head frame (any length; meshgaze normalizes).</summary>
        public Vector3 direction;
        /// <summary>The tracker's validity flag for this sample.</summary>
        public bool valid;

        public GazeSample(double time, Vector3 eyeOrigin, Vector3 direction, bool valid)
        {
            this.time = time;
            this.eyeOrigin = eyeOrigin;
            this.direction = direction;
            this.valid = valid;
        }
    }

    /// <summary>
    /// A source of gaze samples. <see cref="Poll"/> is called once a frame, from LateUpdate; a
    /// provider that runs at the tracker's rate hands over every sample that arrived since the
    /// last call, a per-frame provider one sample at <c>now</c>.
    /// </summary>
    public interface IGazeProvider
    {
        /// <summary>Appends the new samples with <c>time &lt;= now</c>, oldest first.</summary>
        void Poll(double now, List<GazeSample> samples);
    }
}
